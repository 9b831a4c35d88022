//! Sensor contacts between the car's shapes and the road tiles.
//!
//! Box2D reports a sensor contact as touching when the two convex polygons, each carrying a
//! 0.01 m skin, overlap (`b2TestOverlap`), i.e. when the bare polygons are closer than 0.02 m.
//! We test that with the separating-axis theorem and that margin, and find candidate tiles
//! through a uniform grid over the playfield.

use crate::track::Vec2;

/// Two shapes touch when their polygons are closer than this (two Box2D polygon skins).
pub const TOUCH_MARGIN: f64 = 0.02;

/// A convex polygon with its bounding box.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPoly {
    /// Vertices, counter-clockwise.
    pub pts: Vec<Vec2>,
    /// `[min_x, min_y, max_x, max_y]`.
    pub aabb: [f64; 4],
}

impl ConvexPoly {
    /// The convex hull of `pts` (what Box2D's `b2PolygonShape::Set` keeps), counter-clockwise.
    pub fn hull(pts: &[Vec2]) -> ConvexPoly {
        let mut p: Vec<Vec2> = pts.to_vec();
        p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        p.dedup();
        let cross = |o: Vec2, a: Vec2, b: Vec2| {
            (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
        };
        let mut hull: Vec<Vec2> = Vec::with_capacity(p.len() + 1);
        for pass in 0..2 {
            let start = hull.len();
            let iter: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
                Box::new(p.iter())
            } else {
                Box::new(p.iter().rev())
            };
            for &q in iter {
                while hull.len() >= start + 2
                    && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
                {
                    hull.pop();
                }
                hull.push(q);
            }
            hull.pop();
        }
        ConvexPoly::new(hull)
    }

    /// A polygon from vertices already convex and counter-clockwise (or clockwise: SAT does not care).
    pub fn new(pts: Vec<Vec2>) -> ConvexPoly {
        let mut aabb = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in &pts {
            aabb[0] = aabb[0].min(p[0]);
            aabb[1] = aabb[1].min(p[1]);
            aabb[2] = aabb[2].max(p[0]);
            aabb[3] = aabb[3].max(p[1]);
        }
        ConvexPoly { pts, aabb }
    }

    /// True if the polygons are closer than `margin` along every edge normal of both (SAT).
    pub fn touches(&self, other: &ConvexPoly, margin: f64) -> bool {
        if self.aabb[0] > other.aabb[2] + margin
            || other.aabb[0] > self.aabb[2] + margin
            || self.aabb[1] > other.aabb[3] + margin
            || other.aabb[1] > self.aabb[3] + margin
        {
            return false;
        }
        !separated(self, other, margin) && !separated(other, self, margin)
    }
}

/// True if some edge normal of `a` separates `b` from `a` by more than `margin`.
fn separated(a: &ConvexPoly, b: &ConvexPoly, margin: f64) -> bool {
    let n = a.pts.len();
    for i in 0..n {
        let p = a.pts[i];
        let q = a.pts[(i + 1) % n];
        let axis = [q[1] - p[1], p[0] - q[0]];
        let len = (axis[0] * axis[0] + axis[1] * axis[1]).sqrt();
        if len == 0.0 {
            continue;
        }
        let proj = |v: Vec2| (v[0] * axis[0] + v[1] * axis[1]) / len;
        let (mut amin, mut amax) = (f64::INFINITY, f64::NEG_INFINITY);
        for &v in &a.pts {
            let d = proj(v);
            amin = amin.min(d);
            amax = amax.max(d);
        }
        let (mut bmin, mut bmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for &v in &b.pts {
            let d = proj(v);
            bmin = bmin.min(d);
            bmax = bmax.max(d);
        }
        if bmin > amax + margin || amin > bmax + margin {
            return true;
        }
    }
    false
}

/// Road tiles as convex polygons in a uniform grid for neighbourhood queries.
#[derive(Debug, Clone)]
pub struct TileIndex {
    /// Tile polygons (Box2D's convex hull of each quad).
    pub tiles: Vec<ConvexPoly>,
    origin: Vec2,
    cell: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl TileIndex {
    /// Indexes `quads` (one per tile).
    pub fn new(quads: &[[Vec2; 4]]) -> TileIndex {
        let tiles: Vec<ConvexPoly> = quads.iter().map(|q| ConvexPoly::hull(q)).collect();
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for t in &tiles {
            lo = [lo[0].min(t.aabb[0]), lo[1].min(t.aabb[1])];
            hi = [hi[0].max(t.aabb[2]), hi[1].max(t.aabb[3])];
        }
        let cell = 8.0;
        let origin = [lo[0] - 1.0, lo[1] - 1.0];
        let nx = (((hi[0] - origin[0]) / cell) as usize + 2).max(1);
        let ny = (((hi[1] - origin[1]) / cell) as usize + 2).max(1);
        let mut idx = TileIndex {
            tiles,
            origin,
            cell,
            nx,
            ny,
            cells: vec![Vec::new(); nx * ny],
        };
        for (k, t) in idx.tiles.iter().enumerate() {
            let (x0, y0, x1, y1) = idx.cell_range(&t.aabb, TOUCH_MARGIN);
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    idx.cells[cy * nx + cx].push(k as u32);
                }
            }
        }
        idx
    }

    fn cell_range(&self, aabb: &[f64; 4], margin: f64) -> (usize, usize, usize, usize) {
        let f =
            |v: f64, o: f64, n: usize| (((v - o) / self.cell).floor().max(0.0) as usize).min(n - 1);
        (
            f(aabb[0] - margin, self.origin[0], self.nx),
            f(aabb[1] - margin, self.origin[1], self.ny),
            f(aabb[2] + margin, self.origin[0], self.nx),
            f(aabb[3] + margin, self.origin[1], self.ny),
        )
    }

    /// Appends to `out` the indices (ascending, unique) of the tiles `poly` touches.
    pub fn touching(&self, poly: &ConvexPoly, out: &mut Vec<u32>) {
        let start = out.len();
        let (x0, y0, x1, y1) = self.cell_range(&poly.aabb, TOUCH_MARGIN);
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                for &k in &self.cells[cy * self.nx + cx] {
                    if out[start..].contains(&k) {
                        continue;
                    }
                    if self.tiles[k as usize].touches(poly, TOUCH_MARGIN) {
                        out.push(k);
                    }
                }
            }
        }
        out[start..].sort_unstable();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sat_with_margin() {
        let a = ConvexPoly::new(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
        let near = ConvexPoly::new(vec![[1.015, 0.0], [2.0, 0.0], [2.0, 1.0], [1.015, 1.0]]);
        let far = ConvexPoly::new(vec![[1.03, 0.0], [2.0, 0.0], [2.0, 1.0], [1.03, 1.0]]);
        assert!(a.touches(&near, TOUCH_MARGIN));
        assert!(!a.touches(&far, TOUCH_MARGIN));
        let tri = ConvexPoly::hull(&[[0.5, 0.5], [3.0, 3.0], [0.5, 3.0], [1.0, 2.0]]);
        assert_eq!(tri.pts.len(), 3);
        assert!(a.touches(&tri, 0.0));
    }
}
