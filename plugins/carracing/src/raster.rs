//! A supersampling rasteriser that reproduces what Gymnasium's pygame pipeline produces: polygons
//! drawn on a 1000×800 surface with SDL_gfx / pygame fill rules, then area-averaged down
//! (pygame's `smoothscale`) to the output size.
//!
//! Instead of drawing 800 000 pixels and averaging them, we draw only a grid of `ss × ss`
//! samples per output pixel. A sample stands for one pixel of the virtual 1000×800 surface and
//! takes exactly the colour the pygame fill rules give that pixel (integer vertices, the same
//! scanline intersections, inclusive spans), so shapes land where Gymnasium's land. Samples
//! hold palette indices (one byte); the downsampler emulates smoothscale's truncating two-pass
//! average (a uniform colour `c` comes out as `c − 2`).

/// An RGB colour.
pub type Rgb = [u8; 3];

/// Width of Gymnasium's drawing surface.
pub const WINDOW_W: i32 = 1000;
/// Height of Gymnasium's drawing surface.
pub const WINDOW_H: i32 = 800;

/// Blended outline colours stop being added beyond this palette size (the rest is kept for
/// the car and the indicators).
const MAX_BLENDED_PALETTE: usize = 200;

/// Which scanline rules a polygon is filled with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FillRule {
    /// `pygame.gfxdraw.filled_polygon` (SDL_gfx): 16.16 fixed-point intersections, rounded span ends.
    Gfx,
    /// `pygame.draw.polygon`: integer intersections, inclusive spans, horizontal edges drawn.
    Draw,
}

/// The sample canvas.
#[derive(Debug, Clone)]
pub struct Raster {
    out_w: usize,
    out_h: usize,
    ss: usize,
    sw: usize,
    buf: Vec<u8>,
    palette: Vec<Rgb>,
    /// For window column X in 0..=1000: the first sample column whose window pixel is ≥ X.
    col_of_x: Vec<usize>,
    /// For final window row Y in 0..=800: the first sample row whose window row is ≥ Y.
    row_of_y: Vec<usize>,
    /// Final window row of each sample row.
    win_row: Vec<i32>,
    /// Palette index of `old` blended towards `new` with `alpha`: an open-addressing table of
    /// `(generation, key, index)` with key `old | new << 8 | alpha << 16`, emptied by bumping
    /// the generation.
    blends: Vec<(u32, u32, u8)>,
    generation: u32,
}

/// Slots of the blend table (a power of two, well above the palette's 256 colours).
const BLEND_SLOTS: usize = 4096;

impl Raster {
    /// A canvas producing `out_w × out_h` pixels from `ss × ss` samples per pixel.
    pub fn new(out_w: usize, out_h: usize, ss: usize) -> Raster {
        let ss = ss.max(1);
        let (sw, sh) = (out_w * ss, out_h * ss);
        let win_col: Vec<i32> = (0..sw)
            .map(|i| ((i as f64 + 0.5) * WINDOW_W as f64 / sw as f64).floor() as i32)
            .collect();
        let win_row: Vec<i32> = (0..sh)
            .map(|j| ((j as f64 + 0.5) * WINDOW_H as f64 / sh as f64).floor() as i32)
            .collect();
        let first_at_least = |v: &[i32], x: i32| v.partition_point(|&w| w < x);
        let col_of_x = (0..=WINDOW_W)
            .map(|x| first_at_least(&win_col, x))
            .collect();
        let row_of_y = (0..=WINDOW_H)
            .map(|y| first_at_least(&win_row, y))
            .collect();
        Raster {
            out_w,
            out_h,
            ss,
            sw,
            buf: vec![0; sw * sh],
            palette: Vec::new(),
            col_of_x,
            row_of_y,
            win_row,
            blends: vec![(0, 0, 0); BLEND_SLOTS],
            generation: 1,
        }
    }

    /// Output width in pixels.
    pub fn width(&self) -> usize {
        self.out_w
    }

    /// Output height in pixels.
    pub fn height(&self) -> usize {
        self.out_h
    }

    /// Clears to `colour` and forgets the palette.
    pub fn clear(&mut self, colour: Rgb) {
        self.palette.clear();
        self.generation = self.generation.wrapping_add(1).max(1);
        let c = self.colour(colour);
        self.buf.fill(c);
    }

    /// The palette index of `colour` (added if new).
    pub fn colour(&mut self, colour: Rgb) -> u8 {
        if let Some(i) = self.palette.iter().position(|&c| c == colour) {
            return i as u8;
        }
        assert!(self.palette.len() < 256, "raster palette overflow");
        self.palette.push(colour);
        (self.palette.len() - 1) as u8
    }

    /// Fills the rectangle of final window rows `[y0, y1)` (all columns) with `colour`.
    pub fn fill_rows(&mut self, y0: i32, y1: i32, colour: u8) {
        let j0 = self.row_of_y[y0.clamp(0, WINDOW_H) as usize];
        let j1 = self.row_of_y[y1.clamp(0, WINDOW_H) as usize];
        self.buf[j0 * self.sw..j1 * self.sw].fill(colour);
    }

    /// Fills a polygon with integer window vertices (`xs`, `ys`).
    ///
    /// `flipped`: the vertices are in the pre-flip frame (Gymnasium draws the world upside down
    /// and flips the surface), so vertex row `y` lands on final row `799 − y`. Only final rows
    /// `< max_row` are touched (the indicator bar covers the rest).
    pub fn fill_polygon(
        &mut self,
        xs: &[i32],
        ys: &[i32],
        rule: FillRule,
        flipped: bool,
        max_row: i32,
        colour: u8,
    ) {
        let n = xs.len();
        if n < 3 {
            return;
        }
        let miny = *ys.iter().min().unwrap();
        let maxy = *ys.iter().max().unwrap();
        let minx = *xs.iter().min().unwrap();
        let maxx = *xs.iter().max().unwrap();
        if maxx < 0 || minx >= WINDOW_W {
            return;
        }
        // final rows covered by vertex rows miny..=maxy
        let (f0, f1) = if flipped {
            (WINDOW_H - 1 - maxy, WINDOW_H - 1 - miny)
        } else {
            (miny, maxy)
        };
        let f0 = f0.max(0);
        let f1 = f1.min(max_row.min(WINDOW_H) - 1);
        if f0 > f1 {
            return;
        }
        let j0 = self.row_of_y[f0 as usize];
        let j1 = self.row_of_y[(f1 + 1) as usize];
        let mut ints: [i32; 16] = [0; 16];
        for j in j0..j1 {
            let fy = self.win_row[j];
            let y = if flipped { WINDOW_H - 1 - fy } else { fy };
            let mut k = 0;
            if rule == FillRule::Draw && miny == maxy {
                self.span(j, minx, maxx, colour);
                continue;
            }
            for i in 0..n {
                let prev = if i == 0 { n - 1 } else { i - 1 };
                let (mut y1, mut y2) = (ys[prev], ys[i]);
                let (x1, x2);
                if y1 < y2 {
                    x1 = xs[prev];
                    x2 = xs[i];
                } else if y1 > y2 {
                    y2 = ys[prev];
                    y1 = ys[i];
                    x2 = xs[prev];
                    x1 = xs[i];
                } else {
                    continue;
                }
                let hit = match rule {
                    FillRule::Gfx => (y >= y1 && y < y2) || (y == maxy && y > y1 && y <= y2),
                    FillRule::Draw => (y >= y1 && y < y2) || (y == maxy && y2 == maxy),
                };
                if hit && k < ints.len() {
                    // C `int` arithmetic, as SDL_gfx and pygame compute it.
                    ints[k] = match rule {
                        FillRule::Gfx => (65536i32.wrapping_mul(y - y1) / (y2 - y1))
                            .wrapping_mul(x2 - x1)
                            .wrapping_add(65536i32.wrapping_mul(x1)),
                        FillRule::Draw => (y - y1).wrapping_mul(x2 - x1) / (y2 - y1) + x1,
                    };
                    k += 1;
                }
            }
            let ints = &mut ints[..k];
            ints.sort_unstable();
            for pair in ints.chunks_exact(2) {
                let (xa, xb) = match rule {
                    FillRule::Gfx => {
                        let a = pair[0] + 1;
                        let b = pair[1] - 1;
                        (
                            (a >> 16) + ((a & 32768) >> 15),
                            (b >> 16) + ((b & 32768) >> 15),
                        )
                    }
                    FillRule::Draw => (pair[0], pair[1]),
                };
                self.span(j, xa, xb, colour);
            }
            if rule == FillRule::Draw {
                // horizontal edges strictly inside the polygon's row range
                for i in 0..n {
                    let prev = if i == 0 { n - 1 } else { i - 1 };
                    if ys[i] == y && ys[prev] == y && miny < y && y < maxy {
                        self.span(j, xs[i].min(xs[prev]), xs[i].max(xs[prev]), colour);
                    }
                }
            }
        }
    }

    /// Draws SDL_gfx's anti-aliased outline (`aapolygonRGBA`: Wu lines, 8-bit weights) of a
    /// polygon with integer window vertices, blending `colour` into the samples it touches.
    /// Gymnasium draws it before each filled road and grass polygon; the fill then covers the
    /// inner half, and the outer half leaves a faint border.
    pub fn aa_polygon(&mut self, xs: &[i32], ys: &[i32], flipped: bool, max_row: i32, colour: u8) {
        let n = xs.len();
        for i in 0..n {
            let k = (i + 1) % n;
            self.aa_line(xs[i], ys[i], xs[k], ys[k], flipped, max_row, colour);
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn aa_line(
        &mut self,
        x1: i32,
        y1: i32,
        x2: i32,
        y2: i32,
        flipped: bool,
        max_row: i32,
        colour: u8,
    ) {
        let (mut x0, mut y0, mut xe, mut ye) = (x1, y1, x2, y2);
        if y0 > ye {
            std::mem::swap(&mut x0, &mut xe);
            std::mem::swap(&mut y0, &mut ye);
        }
        let (mut dx, dy) = (xe - x0, ye - y0);
        let xdir = if dx >= 0 { 1 } else { -1 };
        dx = dx.abs();
        // Full-colour special cases: vertical, horizontal, diagonal.
        if dx == 0 || dy == 0 || dx == dy {
            let steps = dx.max(dy);
            let (sx, sy) = (if dx == 0 { 0 } else { xdir }, if dy == 0 { 0 } else { 1 });
            let (lo, hi) = self.visible_steps(x0, y0, sx, sy, steps, flipped, max_row);
            for t in lo..=hi {
                self.blend_pixel(x0 + sx * t, y0 + sy * t, flipped, max_row, colour, 255);
            }
            return;
        }
        // The first pixel in full colour (the end point is not drawn).
        self.blend_pixel(x1, y1, flipped, max_row, colour, 255);
        if dy > dx {
            // y-major: one pixel pair per row; visit only rows that carry samples.
            let erradj = (((dx as u32) << 16) / dy as u32) << 16;
            let (lo, hi) = self.visible_steps(x0, y0, 0, 1, dy - 1, flipped, max_row);
            for t in lo.max(1)..=hi.min(dy - 1) {
                let y = y0 + t;
                let fy = if flipped { WINDOW_H - 1 - y } else { y };
                if !(0..WINDOW_H).contains(&fy)
                    || self.row_of_y[fy as usize] == self.row_of_y[fy as usize + 1]
                {
                    continue;
                }
                let acc = (t as u64) * erradj as u64;
                let wraps = (acc >> 32) as i32;
                let wgt = ((acc as u32) >> 24) as i32;
                let x = x0 + xdir * wraps;
                self.blend_pixel(x, y, flipped, max_row, colour, (255 * (255 - wgt)) >> 8);
                self.blend_pixel(x + xdir, y, flipped, max_row, colour, (255 * wgt) >> 8);
            }
        } else {
            // x-major: one pixel pair per column; visit only columns that carry samples.
            let erradj = (((dy as u32) << 16) / dx as u32) << 16;
            let (lo, hi) = self.visible_steps(x0, y0, xdir, 0, dx - 1, flipped, max_row);
            for t in lo.max(1)..=hi.min(dx - 1) {
                let x = x0 + xdir * t;
                if !(0..WINDOW_W).contains(&x)
                    || self.col_of_x[x as usize] == self.col_of_x[x as usize + 1]
                {
                    continue;
                }
                let acc = (t as u64) * erradj as u64;
                let wraps = (acc >> 32) as i32;
                let wgt = ((acc as u32) >> 24) as i32;
                let y = y0 + wraps;
                self.blend_pixel(x, y, flipped, max_row, colour, (255 * (255 - wgt)) >> 8);
                self.blend_pixel(x, y + 1, flipped, max_row, colour, (255 * wgt) >> 8);
            }
        }
    }

    /// The range of steps `t` in `0..=steps` for which `(x0 + sx·t, y0 + sy·t)` can be inside the
    /// window (one pixel of slack for the paired pixel).
    #[allow(clippy::too_many_arguments)]
    fn visible_steps(
        &self,
        x0: i32,
        y0: i32,
        sx: i32,
        sy: i32,
        steps: i32,
        flipped: bool,
        max_row: i32,
    ) -> (i32, i32) {
        let (mut lo, mut hi) = (0, steps);
        let (ylo, yhi) = if flipped {
            (WINDOW_H - max_row - 1, WINDOW_H - 1)
        } else {
            (0, max_row - 1)
        };
        let mut clip = |p0: i32, s: i32, a: i32, b: i32| {
            if s > 0 {
                lo = lo.max(a - 1 - p0);
                hi = hi.min(b + 1 - p0);
            } else if s < 0 {
                lo = lo.max(p0 - b - 1);
                hi = hi.min(p0 - a + 1);
            } else if p0 < a - 1 || p0 > b + 1 {
                hi = -1;
            }
        };
        clip(x0, sx, 0, WINDOW_W - 1);
        clip(y0, sy, ylo, yhi);
        (lo, hi)
    }

    /// Blends `colour` with `alpha` (SDL_gfx: `old + ((new − old)·alpha >> 8)`) into the samples
    /// standing for window pixel `(x, y)`.
    fn blend_pixel(&mut self, x: i32, y: i32, flipped: bool, max_row: i32, colour: u8, alpha: i32) {
        let fy = if flipped { WINDOW_H - 1 - y } else { y };
        // Weights in 8 levels, to keep the palette small.
        let alpha = if alpha >= 255 {
            255
        } else {
            ((alpha + 16) / 32) * 32
        };
        if !(0..WINDOW_W).contains(&x) || !(0..max_row.min(WINDOW_H)).contains(&fy) || alpha <= 0 {
            return;
        }
        let (j0, j1) = (self.row_of_y[fy as usize], self.row_of_y[fy as usize + 1]);
        let (i0, i1) = (self.col_of_x[x as usize], self.col_of_x[x as usize + 1]);
        for j in j0..j1 {
            for i in i0..i1 {
                let k = j * self.sw + i;
                let old = self.buf[k];
                if alpha >= 255 {
                    self.buf[k] = colour;
                    continue;
                }
                let key = old as u32 | (colour as u32) << 8 | (alpha as u32) << 16;
                let mut slot = (key.wrapping_mul(0x9E37_79B1) >> 20) as usize & (BLEND_SLOTS - 1);
                let idx = loop {
                    let (g, kk, v) = self.blends[slot];
                    if g == self.generation && kk == key {
                        break Some(v);
                    }
                    if g != self.generation {
                        break None;
                    }
                    slot = (slot + 1) & (BLEND_SLOTS - 1);
                };
                let idx = match idx {
                    Some(idx) => idx,
                    None => {
                        let (o, c) = (self.palette[old as usize], self.palette[colour as usize]);
                        let mix: Rgb = std::array::from_fn(|ch| {
                            (o[ch] as i32 + (((c[ch] as i32 - o[ch] as i32) * alpha) >> 8)) as u8
                        });
                        if self.palette.len() >= MAX_BLENDED_PALETTE && !self.palette.contains(&mix)
                        {
                            continue; // palette nearly full: leave the sample as it is
                        }
                        let idx = self.colour(mix);
                        self.blends[slot] = (self.generation, key, idx);
                        idx
                    }
                };
                self.buf[k] = idx;
            }
        }
    }

    /// Colours the samples of row `j` whose window column lies in `[xa, xb]`.
    fn span(&mut self, j: usize, xa: i32, xb: i32, colour: u8) {
        let (xa, xb) = (xa.min(xb), xa.max(xb));
        if xb < 0 || xa >= WINDOW_W {
            return;
        }
        let i0 = self.col_of_x[xa.max(0) as usize];
        let i1 = self.col_of_x[(xb.min(WINDOW_W - 1) + 1) as usize];
        if i0 < i1 {
            self.buf[j * self.sw + i0..j * self.sw + i1].fill(colour);
        }
    }

    /// Averages the samples down to `out` (`out_h × out_w × 3` bytes, RGB), like smoothscale:
    /// two truncating passes (X then Y), each losing just under one grey level.
    pub fn downsample(&self, out: &mut [u8]) {
        assert_eq!(out.len(), self.out_w * self.out_h * 3);
        let ss = self.ss;
        let (kx, dx) = pass_constants(WINDOW_W as usize, self.out_w);
        let (ky, dy) = pass_constants(WINDOW_H as usize, self.out_h);
        // Fixed point (16 bits): a pass maps a sum of `ss` values to ⌊sum/ss·gain − loss⌋.
        let fixed = |gain: f32, loss: f32| {
            (
                ((gain / ss as f32) * 65536.0).round() as i32,
                (loss * 65536.0).round() as i32,
            )
        };
        let (gx, lx) = fixed(kx, dx);
        let (gy, ly) = fixed(ky, dy);
        // Palette colours already reduced by smoothscale's two-level loss on uniform areas.
        let mut flat = [[0u8; 3]; 256];
        for (f, c) in flat.iter_mut().zip(&self.palette) {
            *f = [
                c[0].saturating_sub(2),
                c[1].saturating_sub(2),
                c[2].saturating_sub(2),
            ];
        }
        let mixed = |band: &[u8], u: usize, o: &mut [u8]| {
            let mut acc = [0i32; 3];
            for r in 0..ss {
                let mut sum = [0i32; 3];
                for &s in &band[r * self.sw + u * ss..r * self.sw + u * ss + ss] {
                    let c = self.palette[s as usize];
                    sum[0] += c[0] as i32;
                    sum[1] += c[1] as i32;
                    sum[2] += c[2] as i32;
                }
                for ch in 0..3 {
                    acc[ch] += (sum[ch] * gx - lx).max(0) >> 16;
                }
            }
            for ch in 0..3 {
                o[ch] = ((acc[ch] * gy - ly).max(0) >> 16).min(255) as u8;
            }
        };
        for (v, out_row) in out.chunks_exact_mut(self.out_w * 3).enumerate() {
            let band = &self.buf[v * ss * self.sw..(v + 1) * ss * self.sw];
            if ss == 4 {
                // Fast path: a pixel is uniform when its four 4-byte sample rows are the same
                // word and that word repeats one byte.
                let rows: Vec<&[u8]> = band.chunks_exact(self.sw).collect();
                let words = rows[0]
                    .chunks_exact(4)
                    .zip(rows[1].chunks_exact(4))
                    .zip(rows[2].chunks_exact(4))
                    .zip(rows[3].chunks_exact(4));
                for (u, ((((a, b), c), d), o)) in words.zip(out_row.chunks_exact_mut(3)).enumerate()
                {
                    let w = u32::from_ne_bytes([a[0], a[1], a[2], a[3]]);
                    if w == a[0] as u32 * 0x0101_0101 && a == b && a == c && a == d {
                        o.copy_from_slice(&flat[a[0] as usize]);
                    } else {
                        mixed(band, u, o);
                    }
                }
                continue;
            }
            for (u, o) in out_row.chunks_exact_mut(3).enumerate() {
                let first = band[u * ss];
                let uniform = (0..ss).all(|r| {
                    band[r * self.sw + u * ss..r * self.sw + u * ss + ss]
                        .iter()
                        .all(|&s| s == first)
                });
                if uniform {
                    o.copy_from_slice(&flat[first as usize]);
                } else {
                    mixed(band, u, o);
                }
            }
        }
    }
}

/// smoothscale's gain and mean truncation loss for one pass from `src` to `dst` pixels: the
/// output is `⌊mean·gain − loss⌋`, where `gain = space·recip/2³²` and the loss is the expected
/// flooring of the two partial pixels at the window's ends.
fn pass_constants(src: usize, dst: usize) -> (f32, f32) {
    let space = (65536 * src / dst) as f64;
    let recip = (4_294_967_296.0 / space).floor();
    let gain = space * recip / 4_294_967_296.0;
    let loss = recip / 65536.0;
    (gain as f32, loss as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_colour_loses_two_levels() {
        let mut r = Raster::new(96, 96, 2);
        r.clear([102, 204, 255]);
        let mut out = vec![0; 96 * 96 * 3];
        r.downsample(&mut out);
        assert_eq!(&out[..3], &[100, 202, 253]);
    }

    #[test]
    fn half_covered_pixels_average() {
        // A polygon covering window columns 0..=505: output column 48 (window 500..510.4) is
        // about half covered.
        let mut r = Raster::new(96, 96, 4);
        r.clear([0, 0, 0]);
        let white = r.colour([255, 255, 255]);
        r.fill_polygon(
            &[0, 505, 505, 0],
            &[0, 0, 799, 799],
            FillRule::Draw,
            false,
            800,
            white,
        );
        let mut out = vec![0; 96 * 96 * 3];
        r.downsample(&mut out);
        assert_eq!(out[0], 253);
        assert_eq!(out[95 * 3], 0);
        assert_eq!(out[47 * 3], 253);
        assert!(out[48 * 3] > 100 && out[48 * 3] < 150, "{}", out[48 * 3]);
    }
}
