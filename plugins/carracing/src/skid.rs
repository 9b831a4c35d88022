//! Skid marks: the black (road) or mud-coloured (grass) trails Gymnasium draws behind skidding
//! wheels in its human and `rgb_array` frames (never in the state).

use crate::raster::Rgb;
use crate::track::Vec2;
use std::collections::VecDeque;

/// Colour of a skid mark on the road.
pub const ROAD_SKID: Rgb = [0, 0, 0];
/// Colour of a skid mark on grass.
pub const GRASS_SKID: Rgb = [102, 102, 0];
/// At most this many marks are kept (the oldest go first).
pub const MAX_MARKS: usize = 30;
/// A mark grows to at most this many points.
pub const MAX_POINTS: usize = 30;

/// One trail.
#[derive(Debug, Clone, PartialEq)]
pub struct Mark {
    /// Wheel positions along the trail.
    pub points: Vec<Vec2>,
    /// Made on grass (mud colour) or road (black).
    pub grass: bool,
    id: u64,
}

impl Mark {
    /// The colour the mark is drawn in.
    pub fn colour(&self) -> Rgb {
        if self.grass {
            GRASS_SKID
        } else {
            ROAD_SKID
        }
    }
}

/// The mark a wheel is extending: its id, surface and length (kept here too, because a mark
/// evicted from the deque still absorbs points in Gymnasium, invisibly).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Current {
    id: u64,
    grass: bool,
    len: usize,
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct WheelTrail {
    start: Option<Vec2>,
    mark: Option<Current>,
}

/// The marks of one car, updated once per step with each wheel's skid state.
#[derive(Debug, Clone, Default)]
pub struct SkidMarks {
    marks: VecDeque<Mark>,
    wheels: [WheelTrail; 4],
    next_id: u64,
}

impl SkidMarks {
    /// Forgets every mark.
    pub fn clear(&mut self) {
        *self = SkidMarks::default();
    }

    /// The current marks, oldest first.
    pub fn marks(&self) -> impl Iterator<Item = &Mark> {
        self.marks.iter()
    }

    /// Wheel `i` at `pos` (its position when the step's forces were computed) skidded or not,
    /// on grass or road: the first skidding step remembers the start, the second starts a mark,
    /// further ones extend it while the surface stays the same and it has room.
    pub fn update(&mut self, i: usize, pos: Vec2, skidding: bool, grass: bool) {
        let w = &mut self.wheels[i];
        if !skidding {
            *w = WheelTrail::default();
            return;
        }
        if let Some(cur) = &mut w.mark {
            if cur.grass == grass && cur.len < MAX_POINTS {
                cur.len += 1;
                if let Some(m) = self.marks.iter_mut().find(|m| m.id == cur.id) {
                    m.points.push(pos);
                }
                return;
            }
        }
        match w.start.take() {
            None => w.start = Some(pos),
            Some(start) => {
                let id = self.next_id;
                self.next_id += 1;
                self.marks.push_back(Mark {
                    points: vec![start, pos],
                    grass,
                    id,
                });
                w.mark = Some(Current { id, grass, len: 2 });
                while self.marks.len() > MAX_MARKS {
                    self.marks.pop_front();
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marks_start_on_the_second_skidding_step_and_grow() {
        let mut s = SkidMarks::default();
        s.update(0, [0.0, 0.0], true, false);
        assert_eq!(s.marks().count(), 0);
        s.update(0, [0.0, 1.0], true, false);
        s.update(0, [0.0, 2.0], true, false);
        let m: Vec<&Mark> = s.marks().collect();
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].points, vec![[0.0, 0.0], [0.0, 1.0], [0.0, 2.0]]);
        // Changing surface starts over: remember a start, then a new mark.
        s.update(0, [0.0, 3.0], true, true);
        s.update(0, [0.0, 4.0], true, true);
        assert_eq!(s.marks().count(), 2);
        assert_eq!(s.marks().last().unwrap().colour(), GRASS_SKID);
        s.update(0, [0.0, 5.0], false, true);
        for k in 0..100 {
            s.update(1, [k as f64, 0.0], true, false);
            s.update(1, [k as f64, 0.5], false, false);
        }
        assert_eq!(s.marks().count(), 2, "one-step skids never make marks");
    }
}
