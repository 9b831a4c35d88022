//! Track generation, exactly as Gymnasium's CarRacing-v3 `_create_track` does it (f64, same
//! random draws), and the tile and kerb polygons derived from it.

use crate::rng::NumpyRng;
use std::f64::consts::PI;

/// World units per drawing unit of the track (Gymnasium's `SCALE`).
pub const SCALE: f64 = 6.0;
/// Mean checkpoint radius (m).
pub const TRACK_RAD: f64 = 900.0 / SCALE;
/// Half side of the square playfield (m); leaving it ends the episode.
pub const PLAYFIELD: f64 = 2000.0 / SCALE;
/// Distance between consecutive track points (m).
pub const TRACK_DETAIL_STEP: f64 = 21.0 / SCALE;
/// Maximum heading change per track point (rad).
pub const TRACK_TURN_RATE: f64 = 0.31;
/// Half width of the road (m).
pub const TRACK_WIDTH: f64 = 40.0 / SCALE;
/// Width of the red/white kerbs (m).
pub const BORDER: f64 = 8.0 / SCALE;
/// Number of consecutive sharp track points that earn a kerb.
pub const BORDER_MIN_COUNT: usize = 4;
/// Size of a grass patch (m).
pub const GRASS_DIM: f64 = PLAYFIELD / 20.0;
/// Number of random checkpoints the track is traced through.
pub const CHECKPOINTS: usize = 12;

/// A 2-D point or vector (metres).
pub type Vec2 = [f64; 2];

/// One point of the traced centre line: `(alpha, beta, x, y)` in Gymnasium's terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// Polar angle of the point around the origin (as stored by the tracer).
    pub alpha: f64,
    /// Heading of the road's "right" direction: the road at this point runs along `(-sin β, cos β)`.
    pub beta: f64,
    /// Position.
    pub x: f64,
    /// Position.
    pub y: f64,
}

/// A closed track: centre points, one road tile per point and kerbs on sharp turns.
#[derive(Debug, Clone)]
pub struct Track {
    /// The centre line; `points[0]` is the start (the car starts there, facing along the road).
    pub points: Vec<TrackPoint>,
    /// Tile `i` spans from point `i-1` to point `i`: `[road1_l, road1_r, road2_r, road2_l]`.
    pub tiles: Vec<[Vec2; 4]>,
    /// Kerb quads with the index of the tile they belong to and whether they are white (even tile).
    pub kerbs: Vec<Kerb>,
    /// How many tracing attempts this track took (1 unless an attempt failed).
    pub attempts: u32,
}

/// A red or white kerb quad on the inside of a sharp turn (drawn only; it has no physics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kerb {
    /// The tile it is drawn after.
    pub tile: usize,
    /// The quad.
    pub quad: [Vec2; 4],
    /// White (even tile index) or red.
    pub white: bool,
}

impl Track {
    /// Generates the track Gymnasium generates from this random stream: tries until an attempt
    /// succeeds, each attempt drawing 24 numbers.
    pub fn generate(rng: &mut NumpyRng) -> Track {
        let mut attempts = 0;
        loop {
            attempts += 1;
            if let Some(mut t) = Track::attempt(rng) {
                t.attempts = attempts;
                return t;
            }
        }
    }

    /// Number of tiles.
    pub fn len(&self) -> usize {
        self.tiles.len()
    }

    /// True if the track has no tiles (never for a generated track).
    pub fn is_empty(&self) -> bool {
        self.tiles.is_empty()
    }

    /// Length of the closed centre line (m), including the closing segment.
    pub fn length(&self) -> f64 {
        let n = self.points.len();
        (0..n)
            .map(|i| {
                let a = self.points[i];
                let b = self.points[(i + n - 1) % n];
                ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt()
            })
            .sum()
    }

    /// The polygons drawn for the road in Gymnasium's order: each tile, then its kerb if any.
    /// Items are `(polygon, Some(tile index) | None for a kerb, white kerb)`.
    pub fn draw_order(&self) -> Vec<DrawPoly> {
        let mut out = Vec::with_capacity(self.tiles.len() + self.kerbs.len());
        let mut k = 0;
        for (i, quad) in self.tiles.iter().enumerate() {
            out.push(DrawPoly {
                quad: *quad,
                kind: PolyKind::Tile(i),
            });
            while k < self.kerbs.len() && self.kerbs[k].tile == i {
                out.push(DrawPoly {
                    quad: self.kerbs[k].quad,
                    kind: PolyKind::Kerb {
                        white: self.kerbs[k].white,
                    },
                });
                k += 1;
            }
        }
        out
    }

    fn attempt(rng: &mut NumpyRng) -> Option<Track> {
        // 1. checkpoints
        let mut checkpoints = [(0.0f64, 0.0f64, 0.0f64); CHECKPOINTS];
        let mut start_alpha = 0.0;
        for (c, cp) in checkpoints.iter_mut().enumerate() {
            let noise = rng.uniform(0.0, 2.0 * PI * 1.0 / CHECKPOINTS as f64);
            let mut alpha = 2.0 * PI * c as f64 / CHECKPOINTS as f64 + noise;
            let mut rad = rng.uniform(TRACK_RAD / 3.0, TRACK_RAD);
            if c == 0 {
                alpha = 0.0;
                rad = 1.5 * TRACK_RAD;
            }
            if c == CHECKPOINTS - 1 {
                alpha = 2.0 * PI * c as f64 / CHECKPOINTS as f64;
                start_alpha = 2.0 * PI * (-0.5) / CHECKPOINTS as f64;
                rad = 1.5 * TRACK_RAD;
            }
            *cp = (alpha, rad * alpha.cos(), rad * alpha.sin());
        }

        // 2. trace the centre line towards the checkpoints
        let (mut x, mut y, mut beta) = (1.5 * TRACK_RAD, 0.0f64, 0.0f64);
        let mut dest_i = 0usize;
        let mut laps = 0;
        let mut track: Vec<TrackPoint> = Vec::with_capacity(2500);
        let mut no_freeze = 2500;
        let mut visited_other_side = false;
        loop {
            let mut alpha = y.atan2(x);
            if visited_other_side && alpha > 0.0 {
                laps += 1;
                visited_other_side = false;
            }
            if alpha < 0.0 {
                visited_other_side = true;
                alpha += 2.0 * PI;
            }
            loop {
                let mut failed = true;
                loop {
                    if alpha <= checkpoints[dest_i % CHECKPOINTS].0 {
                        failed = false;
                        break;
                    }
                    dest_i += 1;
                    if dest_i.is_multiple_of(CHECKPOINTS) {
                        break;
                    }
                }
                if !failed {
                    break;
                }
                alpha -= 2.0 * PI;
            }
            let (_, dest_x, dest_y) = checkpoints[dest_i % CHECKPOINTS];
            let r1x = beta.cos();
            let r1y = beta.sin();
            let p1x = -r1y;
            let p1y = r1x;
            let dest_dx = dest_x - x;
            let dest_dy = dest_y - y;
            let mut proj = r1x * dest_dx + r1y * dest_dy;
            while beta - alpha > 1.5 * PI {
                beta -= 2.0 * PI;
            }
            while beta - alpha < -1.5 * PI {
                beta += 2.0 * PI;
            }
            let prev_beta = beta;
            proj *= SCALE;
            if proj > 0.3 {
                beta -= TRACK_TURN_RATE.min((0.001 * proj).abs());
            }
            if proj < -0.3 {
                beta += TRACK_TURN_RATE.min((0.001 * proj).abs());
            }
            x += p1x * TRACK_DETAIL_STEP;
            y += p1y * TRACK_DETAIL_STEP;
            track.push(TrackPoint {
                alpha,
                beta: prev_beta * 0.5 + beta * 0.5,
                x,
                y,
            });
            if laps > 4 {
                break;
            }
            no_freeze -= 1;
            if no_freeze == 0 {
                break;
            }
        }

        // 3. the closed loop: between the last two counter-clockwise crossings of start_alpha
        let (mut i1, mut i2) = (None, None);
        let mut i = track.len();
        loop {
            i -= 1;
            if i == 0 {
                return None;
            }
            let pass = track[i].alpha > start_alpha && track[i - 1].alpha <= start_alpha;
            if pass && i2.is_none() {
                i2 = Some(i);
            } else if pass && i1.is_none() {
                i1 = Some(i);
                break;
            }
        }
        let (i1, i2) = (i1?, i2?);
        let track: Vec<TrackPoint> = track[i1..i2 - 1].to_vec();
        let n = track.len();
        if n == 0 {
            return None;
        }

        // 4. glue check (component-wise, as Gymnasium does it)
        let first_beta = track[0].beta;
        let gx = first_beta.cos() * (track[0].x - track[n - 1].x);
        let gy = first_beta.sin() * (track[0].y - track[n - 1].y);
        if (gx * gx + gy * gy).sqrt() > TRACK_DETAIL_STEP {
            return None;
        }

        // 5. kerbs on sharp turns (cyclic indices, in-place propagation in Gymnasium's order)
        let at = |k: isize| track[k.rem_euclid(n as isize) as usize].beta;
        let mut border = vec![false; n];
        for (i, b) in border.iter_mut().enumerate() {
            let mut good = true;
            let mut oneside = 0.0f64;
            for neg in 0..BORDER_MIN_COUNT as isize {
                let beta1 = at(i as isize - neg);
                let beta2 = at(i as isize - neg - 1);
                good &= (beta1 - beta2).abs() > TRACK_TURN_RATE * 0.2;
                oneside += sign(beta1 - beta2);
            }
            good &= oneside.abs() == BORDER_MIN_COUNT as f64;
            *b = good;
        }
        for i in 0..n {
            for neg in 0..BORDER_MIN_COUNT as isize {
                let j = (i as isize - neg).rem_euclid(n as isize) as usize;
                border[j] |= border[i];
            }
        }

        // 6. tiles and kerbs
        let mut tiles = Vec::with_capacity(n);
        let mut kerbs = Vec::new();
        for i in 0..n {
            let p1 = track[i];
            let p2 = track[(i + n - 1) % n];
            let (c1, s1) = (p1.beta.cos(), p1.beta.sin());
            let (c2, s2) = (p2.beta.cos(), p2.beta.sin());
            let road1_l = [p1.x - TRACK_WIDTH * c1, p1.y - TRACK_WIDTH * s1];
            let road1_r = [p1.x + TRACK_WIDTH * c1, p1.y + TRACK_WIDTH * s1];
            let road2_l = [p2.x - TRACK_WIDTH * c2, p2.y - TRACK_WIDTH * s2];
            let road2_r = [p2.x + TRACK_WIDTH * c2, p2.y + TRACK_WIDTH * s2];
            tiles.push([road1_l, road1_r, road2_r, road2_l]);
            if border[i] {
                let side = sign(p2.beta - p1.beta);
                let b1_l = [
                    p1.x + side * TRACK_WIDTH * c1,
                    p1.y + side * TRACK_WIDTH * s1,
                ];
                let b1_r = [
                    p1.x + side * (TRACK_WIDTH + BORDER) * c1,
                    p1.y + side * (TRACK_WIDTH + BORDER) * s1,
                ];
                let b2_l = [
                    p2.x + side * TRACK_WIDTH * c2,
                    p2.y + side * TRACK_WIDTH * s2,
                ];
                let b2_r = [
                    p2.x + side * (TRACK_WIDTH + BORDER) * c2,
                    p2.y + side * (TRACK_WIDTH + BORDER) * s2,
                ];
                kerbs.push(Kerb {
                    tile: i,
                    quad: [b1_l, b1_r, b2_r, b2_l],
                    white: i % 2 == 0,
                });
            }
        }
        Some(Track {
            points: track,
            tiles,
            kerbs,
            attempts: 1,
        })
    }
}

/// What a road polygon is, for colouring.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolyKind {
    /// Road tile with this index.
    Tile(usize),
    /// Kerb, white or red.
    Kerb {
        /// White (even tile) or red (odd tile).
        white: bool,
    },
}

/// One road polygon in drawing order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawPoly {
    /// Corners in world coordinates.
    pub quad: [Vec2; 4],
    /// Tile or kerb.
    pub kind: PolyKind,
}

/// numpy's `sign` (0 for 0; NaN gives 0 where numpy gives NaN).
pub(crate) fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}
