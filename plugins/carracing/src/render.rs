//! Drawing the scene the way Gymnasium's `_render` does: camera, playfield, grass, road, car,
//! indicator bar and score, into a [`Raster`].

use crate::car::{
    rotate, Car, HULL_POLY1, HULL_POLY2, HULL_POLY3, HULL_POLY4, SIZE, WHEEL_R, WHEEL_W,
};
use crate::font::text_rects;
use crate::raster::{FillRule, Raster, Rgb, WINDOW_H, WINDOW_W};
use crate::track::{sign, Vec2, GRASS_DIM, PLAYFIELD};

/// Camera zoom at full zoom, window pixels per metre (`ZOOM · SCALE`).
pub const FULL_ZOOM: f64 = 2.7 * 6.0;
/// Hull colour.
pub const HULL_COLOUR: Rgb = [204, 0, 0];
/// Wheel colour.
pub const WHEEL_COLOUR: Rgb = [0, 0, 0];
/// Colour of the wheel's rotating stripe.
pub const WHEEL_STRIPE_COLOUR: Rgb = [77, 77, 77];
/// Final window row where the indicator bar starts.
pub const BAR_TOP: i32 = 700;

/// A filled polygon in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldPoly {
    /// Corners (m).
    pub pts: Vec<Vec2>,
    /// Fill colour.
    pub colour: Rgb,
}

/// The indicator bar's inputs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Indicators {
    /// Hull speed (m/s).
    pub speed: f64,
    /// Wheel spins (rad/s), FL FR RL RR.
    pub omega: [f64; 4],
    /// Front-left steering joint angle (rad).
    pub joint0: f64,
    /// Hull angular velocity (rad/s).
    pub ang_vel: f64,
}

/// Everything one frame shows.
#[derive(Debug, Clone, Copy)]
pub struct Scene<'a> {
    /// Camera target: hull origin.
    pub hull_pos: Vec2,
    /// Camera rotation: hull angle.
    pub hull_angle: f64,
    /// Episode time (s), drives the initial zoom.
    pub t: f64,
    /// Playfield colour.
    pub bg: Rgb,
    /// Grass patch colour.
    pub grass: Rgb,
    /// Road tiles and kerbs in drawing order, with their current colours.
    pub road: &'a [([Vec2; 4], Rgb)],
    /// Skid marks (polylines drawn 2 px wide before the car; Gymnasium omits them in the state).
    pub skid_marks: &'a [(Vec<Vec2>, Rgb)],
    /// Car polygons in drawing order.
    pub car: &'a [WorldPoly],
    /// Indicator values.
    pub indicators: Indicators,
    /// Cumulative reward shown as the score.
    pub score: f64,
    /// Draw gfxdraw's anti-aliased outlines around road and grass polygons (slower, closer).
    pub outlines: bool,
}

/// The car's polygons in Gymnasium's drawing order: per wheel its box and its stripe, then the
/// four hull polygons.
pub fn car_polygons(car: &Car, out: &mut Vec<WorldPoly>) {
    out.clear();
    let (w, r) = (WHEEL_W * SIZE, WHEEL_R * SIZE);
    for i in 0..4 {
        let (c, a) = car.wheel_pose(i);
        let tr = |p: Vec2| {
            let q = rotate(a, p);
            [c[0] + q[0], c[1] + q[1]]
        };
        out.push(WorldPoly {
            pts: vec![tr([-w, r]), tr([w, r]), tr([w, -r]), tr([-w, -r])],
            colour: WHEEL_COLOUR,
        });
        let a1 = car.wheels[i].phase;
        let a2 = a1 + 1.2;
        let (s1, s2) = (a1.sin(), a2.sin());
        let (mut c1, mut c2) = (a1.cos(), a2.cos());
        if s1 > 0.0 && s2 > 0.0 {
            continue;
        }
        if s1 > 0.0 {
            c1 = sign(c1);
        }
        if s2 > 0.0 {
            c2 = sign(c2);
        }
        out.push(WorldPoly {
            pts: vec![
                tr([-w, r * c1]),
                tr([w, r * c1]),
                tr([w, r * c2]),
                tr([-w, r * c2]),
            ],
            colour: WHEEL_STRIPE_COLOUR,
        });
    }
    let tr = |p: &Vec2| {
        let q = rotate(car.angle, [p[0] * SIZE, p[1] * SIZE]);
        [car.pos[0] + q[0], car.pos[1] + q[1]]
    };
    out.push(WorldPoly {
        pts: HULL_POLY1.iter().map(tr).collect(),
        colour: HULL_COLOUR,
    });
    out.push(WorldPoly {
        pts: HULL_POLY2.iter().map(tr).collect(),
        colour: HULL_COLOUR,
    });
    out.push(WorldPoly {
        pts: HULL_POLY3.iter().map(tr).collect(),
        colour: HULL_COLOUR,
    });
    out.push(WorldPoly {
        pts: HULL_POLY4.iter().map(tr).collect(),
        colour: HULL_COLOUR,
    });
}

/// The camera: world point → pre-flip window coordinates, as Gymnasium computes them.
#[derive(Debug, Clone, Copy)]
struct Camera {
    zoom: f64,
    sin: f64,
    cos: f64,
    trans: Vec2,
}

impl Camera {
    fn new(hull_pos: Vec2, hull_angle: f64, t: f64) -> Camera {
        let angle = -hull_angle;
        let zoom = 0.1 * 6.0 * (1.0 - t).max(0.0) + FULL_ZOOM * t.min(1.0);
        let (sin, cos) = angle.sin_cos();
        let scroll = [-hull_pos[0] * zoom, -hull_pos[1] * zoom];
        let rs = [
            cos * scroll[0] - sin * scroll[1],
            sin * scroll[0] + cos * scroll[1],
        ];
        Camera {
            zoom,
            sin,
            cos,
            trans: [WINDOW_W as f64 / 2.0 + rs[0], WINDOW_H as f64 / 4.0 + rs[1]],
        }
    }

    /// Pre-flip window coordinates of `p`.
    fn window(&self, p: Vec2) -> Vec2 {
        let r = [
            self.cos * p[0] - self.sin * p[1],
            self.sin * p[0] + self.cos * p[1],
        ];
        [
            r[0] * self.zoom + self.trans[0],
            r[1] * self.zoom + self.trans[1],
        ]
    }

    /// Window coordinates truncated toward zero (what pygame hands to SDL).
    fn apply(&self, p: Vec2) -> (i32, i32) {
        let [x, y] = self.window(p);
        (
            x.clamp(-32768.0, 32767.0) as i32,
            y.clamp(-32768.0, 32767.0) as i32,
        )
    }
}

impl Camera {
    /// The world point at the centre of the visible world area (pre-flip rows 100..800) and
    /// the radius of a circle around it that holds the whole area, in metres.
    fn view_circle(&self, hull_pos: Vec2) -> (Vec2, f64) {
        // pre-flip (500, 450) is 250 px below the car's (500, 200) in window terms
        let d = 250.0 / self.zoom;
        // inverse rotation of (0, d): R(−angle)·(0, d) with angle = −hull_angle
        let c = [hull_pos[0] + self.sin * d, hull_pos[1] + self.cos * d];
        (c, (500.0f64.hypot(350.0) + 2.0) / self.zoom)
    }
}

/// Reusable buffers for drawing polygons.
#[derive(Debug, Default, Clone)]
pub struct Scratch {
    xs: Vec<i32>,
    ys: Vec<i32>,
    outlines: bool,
}

fn draw_world(
    r: &mut Raster,
    cam: &Camera,
    pts: &[Vec2],
    rule: FillRule,
    colour: u8,
    cull: bool,
    s: &mut Scratch,
) {
    s.xs.clear();
    s.ys.clear();
    for &p in pts {
        let (x, y) = cam.apply(p);
        s.xs.push(x);
        s.ys.push(y);
    }
    if cull {
        // Entirely off-screen polygons draw nothing; skip them early.
        let (minx, maxx) = (
            s.xs.iter().min().copied().unwrap_or(0),
            s.xs.iter().max().copied().unwrap_or(0),
        );
        let (miny, maxy) = (
            s.ys.iter().min().copied().unwrap_or(0),
            s.ys.iter().max().copied().unwrap_or(0),
        );
        if maxx < 0 || minx >= WINDOW_W || maxy < WINDOW_H - BAR_TOP || miny >= WINDOW_H {
            return;
        }
    }
    if rule == FillRule::Gfx && s.outlines {
        r.aa_polygon(&s.xs, &s.ys, true, BAR_TOP, colour);
    }
    r.fill_polygon(&s.xs, &s.ys, rule, true, BAR_TOP, colour);
}

/// Draws `scene` into `r` (not yet downsampled).
pub fn draw(r: &mut Raster, scene: &Scene<'_>, s: &mut Scratch) {
    r.clear([0, 0, 0]);
    s.outlines = scene.outlines;
    let cam = Camera::new(scene.hull_pos, scene.hull_angle, scene.t);
    let bg = r.colour(scene.bg);
    let pf = PLAYFIELD;
    draw_world(
        r,
        &cam,
        &[[pf, pf], [pf, -pf], [-pf, -pf], [-pf, pf]],
        FillRule::Gfx,
        bg,
        false,
        s,
    );
    // Polygons whose first corner is farther from the view than the view's radius plus the
    // largest polygon's size (a grass patch's diagonal, 23.6 m) cannot be visible.
    let (vc, vr) = cam.view_circle(scene.hull_pos);
    let reach = (vr + 24.0).powi(2);
    let near = |p: Vec2| (p[0] - vc[0]).powi(2) + (p[1] - vc[1]).powi(2) <= reach;
    let grass = r.colour(scene.grass);
    let g = GRASS_DIM;
    for gx in (-20..20).step_by(2) {
        for gy in (-20..20).step_by(2) {
            let (x, y) = (gx as f64, gy as f64);
            let quad = [
                [g * x + g, g * y],
                [g * x, g * y],
                [g * x, g * y + g],
                [g * x + g, g * y + g],
            ];
            if near(quad[0]) {
                draw_world(r, &cam, &quad, FillRule::Gfx, grass, true, s);
            }
        }
    }
    for (quad, colour) in scene.road {
        if near(quad[0]) {
            let c = r.colour(*colour);
            draw_world(r, &cam, quad, FillRule::Gfx, c, true, s);
        }
    }
    for (line, colour) in scene.skid_marks {
        let c = r.colour(*colour);
        draw_polyline(r, &cam, line, c, s);
    }
    for poly in scene.car {
        let c = r.colour(poly.colour);
        draw_world(r, &cam, &poly.pts, FillRule::Draw, c, false, s);
    }
    draw_indicators(r, &scene.indicators, scene.score);
}

/// A polyline 2 window pixels wide (`pygame.draw.lines(width=2)`), one quad per segment.
fn draw_polyline(r: &mut Raster, cam: &Camera, pts: &[Vec2], colour: u8, s: &mut Scratch) {
    for seg in pts.windows(2) {
        let (a, b) = (cam.window(seg[0]), cam.window(seg[1]));
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        if len < 1e-9 {
            continue;
        }
        let (nx, ny) = (-dy / len, dx / len);
        let quad = [
            [a[0] + nx, a[1] + ny],
            [b[0] + nx, b[1] + ny],
            [b[0] - nx, b[1] - ny],
            [a[0] - nx, a[1] - ny],
        ];
        s.xs.clear();
        s.ys.clear();
        for q in quad {
            s.xs.push(q[0] as i32);
            s.ys.push(q[1] as i32);
        }
        r.fill_polygon(&s.xs, &s.ys, FillRule::Draw, true, BAR_TOP, colour);
    }
}

fn rect(r: &mut Raster, x0: f64, y0: f64, x1: f64, y1: f64, colour: u8) {
    // pygame.draw.polygon with float corners: truncated to integers.
    let xs = [x0 as i32, x1 as i32, x1 as i32, x0 as i32];
    let ys = [y0 as i32, y0 as i32, y1 as i32, y1 as i32];
    r.fill_polygon(&xs, &ys, FillRule::Draw, false, WINDOW_H, colour);
}

fn draw_indicators(r: &mut Raster, ind: &Indicators, score: f64) {
    let (w, h) = (WINDOW_W as f64, WINDOW_H as f64);
    let s = w / 40.0;
    let hh = h / 40.0;
    let black = r.colour([0, 0, 0]);
    r.fill_rows(BAR_TOP, WINDOW_H, black);
    let vertical = |r: &mut Raster, place: f64, val: f64, raw: f64, colour: Rgb| {
        if raw.abs() > 1e-4 {
            let c = r.colour(colour);
            rect(
                r,
                place * s,
                h - (hh + hh * val),
                (place + 1.0) * s,
                h - hh,
                c,
            );
        }
    };
    vertical(r, 5.0, 0.02 * ind.speed, ind.speed, [255, 255, 255]);
    vertical(r, 7.0, 0.01 * ind.omega[0], ind.omega[0], [0, 0, 255]);
    vertical(r, 8.0, 0.01 * ind.omega[1], ind.omega[1], [0, 0, 255]);
    vertical(r, 9.0, 0.01 * ind.omega[2], ind.omega[2], [51, 0, 255]);
    vertical(r, 10.0, 0.01 * ind.omega[3], ind.omega[3], [51, 0, 255]);
    let horizontal = |r: &mut Raster, place: f64, val: f64, raw: f64, colour: Rgb| {
        if raw.abs() > 1e-4 {
            let c = r.colour(colour);
            rect(
                r,
                place * s,
                h - 4.0 * hh,
                (place + val) * s,
                h - 2.0 * hh,
                c,
            );
        }
    };
    horizontal(r, 20.0, -10.0 * ind.joint0, ind.joint0, [0, 255, 0]);
    horizontal(r, 30.0, -0.8 * ind.ang_vel, ind.ang_vel, [255, 0, 0]);
    let white = r.colour([255, 255, 255]);
    let text = format!("{score:04.0}");
    for [x0, y0, x1, y1] in text_rects(&text, 60, (h - h * 2.5 / 40.0) as i32) {
        r.fill_polygon(
            &[x0, x1, x1, x0],
            &[y0, y0, y1, y1],
            FillRule::Draw,
            false,
            WINDOW_H,
            white,
        );
    }
}
