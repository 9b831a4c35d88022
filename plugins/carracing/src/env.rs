//! The CarRacing environment: episode logic around the track, the car, the contacts and the
//! renderer, with Gymnasium's step order.

use crate::actions::Controls;
use crate::car::{
    Car, FRICTION_LIMIT, HULL_POLY1, HULL_POLY2, HULL_POLY3, HULL_POLY4, SIZE, WHEELPOS, WHEEL_R,
    WHEEL_W,
};
use crate::config::{CarRacingConfig, Variant};
use crate::contact::{ConvexPoly, TileIndex};
use crate::raster::{Raster, Rgb};
use crate::render::{car_polygons, draw, Indicators, Scene, Scratch, WorldPoly};
use crate::rng::NumpyRng;
use crate::skid::SkidMarks;
use crate::track::{PolyKind, Track, Vec2, PLAYFIELD};
use rlrt_core::{Action, BuildContext, Env, EnvConfig, Info, Obs, Space, Step, Validate};

/// Seconds per step.
pub const DT: f64 = 1.0 / 50.0;
/// Side of the square state image.
pub const STATE_SIZE: usize = 96;
/// Width of the human frame.
pub const VIDEO_W: usize = 600;
/// Height of the human frame.
pub const VIDEO_H: usize = 400;
/// Road colour.
pub const ROAD_COLOUR: Rgb = [102, 102, 102];
/// Playfield colour.
pub const BG_COLOUR: Rgb = [102, 204, 102];
/// Grass colour.
pub const GRASS_COLOUR: Rgb = [102, 230, 102];

/// What one physics step produced (before any observation is drawn).
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The step's reward.
    pub reward: f64,
    /// The episode reached a terminal state.
    pub terminated: bool,
    /// The time limit cut the episode.
    pub truncated: bool,
    /// Diagnostics (tiles, hull pose, speed, ...).
    pub info: Info,
}

/// Gymnasium's CarRacing-v3, with the paper's variants and action sets.
pub struct CarRacing {
    config: CarRacingConfig,
    rng: NumpyRng,
    track: Track,
    tiles: TileIndex,
    /// Road polygons in drawing order with their current colours.
    road: Vec<([Vec2; 4], Rgb)>,
    /// For each tile, its index in `road`.
    tile_road: Vec<usize>,
    visited: Vec<bool>,
    car: Car,
    wheel_tiles: [Vec<u32>; 4],
    reward: f64,
    prev_reward: f64,
    tile_visited_count: usize,
    t: f64,
    new_lap: bool,
    steps: u32,
    steps_without_new_tile: u32,
    raster: Raster,
    human: Option<Raster>,
    scratch: Scratch,
    car_polys: Vec<WorldPoly>,
    scratch_tiles: Vec<u32>,
    skid: SkidMarks,
    skid_lines: Vec<(Vec<Vec2>, Rgb)>,
}

fn wheel_box(center: Vec2, angle: f64) -> ConvexPoly {
    let (w, r) = (WHEEL_W * SIZE, WHEEL_R * SIZE);
    let (s, c) = angle.sin_cos();
    let tr = |p: Vec2| {
        [
            center[0] + c * p[0] - s * p[1],
            center[1] + s * p[0] + c * p[1],
        ]
    };
    ConvexPoly::new(vec![tr([-w, r]), tr([w, r]), tr([w, -r]), tr([-w, -r])])
}

fn hull_polys(pos: Vec2, angle: f64) -> [ConvexPoly; 4] {
    let (s, c) = angle.sin_cos();
    let tr = |p: &Vec2| {
        let (x, y) = (p[0] * SIZE, p[1] * SIZE);
        [pos[0] + c * x - s * y, pos[1] + s * x + c * y]
    };
    [
        ConvexPoly::new(HULL_POLY1.iter().map(tr).collect()),
        ConvexPoly::new(HULL_POLY2.iter().map(tr).collect()),
        ConvexPoly::new(HULL_POLY3.iter().map(tr).collect()),
        ConvexPoly::new(HULL_POLY4.iter().map(tr).collect()),
    ]
}

impl CarRacing {
    /// A new environment whose unseeded resets draw from a random seed (call [`Env::reset`]
    /// before stepping). Fails on invalid config values.
    pub fn new(config: CarRacingConfig) -> anyhow::Result<CarRacing> {
        use std::hash::{BuildHasher, Hasher};
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u64(0x5eed);
        CarRacing::with_seed(config, h.finish())
    }

    /// A new environment whose `reset(None)` continues the stream of `seed` (as if the first
    /// reset had been `reset(Some(seed))`). Fails on invalid config values.
    pub fn with_seed(config: CarRacingConfig, seed: u64) -> anyhow::Result<CarRacing> {
        config.validate().map_err(anyhow::Error::msg)?;
        // A placeholder episode from a throwaway stream, so that the env's own stream is
        // untouched until the first reset.
        let track = Track::generate(&mut NumpyRng::new(0));
        let mut env = CarRacing {
            raster: Raster::new(STATE_SIZE, STATE_SIZE, config.supersample),
            human: None,
            config,
            rng: NumpyRng::new(0),
            tiles: TileIndex::new(&track.tiles),
            track,
            road: Vec::new(),
            tile_road: Vec::new(),
            visited: Vec::new(),
            car: Car::at_rest(0.0, 0.0, 0.0),
            wheel_tiles: Default::default(),
            reward: 0.0,
            prev_reward: 0.0,
            tile_visited_count: 0,
            t: 0.0,
            new_lap: false,
            steps: 0,
            steps_without_new_tile: 0,
            scratch: Scratch::default(),
            car_polys: Vec::new(),
            scratch_tiles: Vec::new(),
            skid: SkidMarks::default(),
            skid_lines: Vec::new(),
        };
        env.start_episode();
        env.rng = NumpyRng::new(seed);
        Ok(env)
    }

    /// The configuration.
    pub fn config(&self) -> &CarRacingConfig {
        &self.config
    }

    /// The current track.
    pub fn track(&self) -> &Track {
        &self.track
    }

    /// The car.
    pub fn car(&self) -> &Car {
        &self.car
    }

    /// Number of tiles visited so far.
    pub fn tiles_visited(&self) -> usize {
        self.tile_visited_count
    }

    /// Episode time (s).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Steps taken since reset.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// The cumulative (internal) reward, as shown in the score.
    pub fn total_reward(&self) -> f64 {
        self.reward
    }

    /// True if any wheel touches a tile (as of the last contact update).
    pub fn on_track(&self) -> bool {
        self.wheel_tiles.iter().any(|t| !t.is_empty())
    }

    /// Builds track, car and road state for a new episode from the current random stream and
    /// runs Gymnasium's reset step (contacts of the initial pose; no controls).
    fn start_episode(&mut self) {
        self.track = Track::generate(&mut self.rng);
        self.tiles = TileIndex::new(&self.track.tiles);
        self.road.clear();
        self.tile_road = vec![0; self.track.len()];
        for p in self.track.draw_order() {
            let colour = match p.kind {
                PolyKind::Tile(i) => {
                    self.tile_road[i] = self.road.len();
                    let c = (ROAD_COLOUR[0] as f64 + 0.01 * (i % 3) as f64 * 255.0) as u8;
                    [c, c, c]
                }
                PolyKind::Kerb { white: true } => [255, 255, 255],
                PolyKind::Kerb { white: false } => [255, 0, 0],
            };
            self.road.push((p.quad, colour));
        }
        self.visited = vec![false; self.track.len()];
        self.reward = 0.0;
        self.prev_reward = 0.0;
        self.tile_visited_count = 0;
        self.t = 0.0;
        self.new_lap = false;
        self.steps = 0;
        self.steps_without_new_tile = 0;
        self.skid.clear();
        for w in &mut self.wheel_tiles {
            w.clear();
        }
        let start = self.track.points[0];
        // Contacts of Gymnasium's initial pose: wheels at the unrotated anchor offsets.
        let wheels: [ConvexPoly; 4] = std::array::from_fn(|i| {
            wheel_box(
                [
                    start.x + WHEELPOS[i][0] * SIZE,
                    start.y + WHEELPOS[i][1] * SIZE,
                ],
                start.beta,
            )
        });
        let hull = hull_polys([start.x, start.y], start.beta);
        self.update_contacts(&wheels, &hull);
        self.car = Car::new(start.beta, start.x, start.y);
        self.t += DT;
    }

    /// Box2D's contact update on the given shapes: begin/end for every wheel, tile visits and
    /// rewards, colour changes. Returns whether a new tile was visited.
    fn update_contacts(&mut self, wheels: &[ConvexPoly; 4], hull: &[ConvexPoly; 4]) -> bool {
        let n = self.track.len();
        let mut new_tile = false;
        for (i, poly) in wheels.iter().enumerate() {
            self.scratch_tiles.clear();
            self.tiles.touching(poly, &mut self.scratch_tiles);
            for &k in &self.scratch_tiles {
                if self.wheel_tiles[i].contains(&k) {
                    continue;
                }
                // begin contact
                let k = k as usize;
                let r = self.tile_road[k];
                self.road[r].1 = ROAD_COLOUR;
                if !self.visited[k] {
                    self.visited[k] = true;
                    self.reward += 1000.0 / n as f64;
                    self.tile_visited_count += 1;
                    new_tile = true;
                    if k == 0
                        && self.tile_visited_count as f64 / n as f64
                            > self.config.lap_complete_percent
                    {
                        self.new_lap = true;
                    }
                }
            }
            std::mem::swap(&mut self.wheel_tiles[i], &mut self.scratch_tiles);
        }
        for poly in hull {
            self.scratch_tiles.clear();
            self.tiles.touching(poly, &mut self.scratch_tiles);
            for &k in &self.scratch_tiles {
                let r = self.tile_road[k as usize];
                self.road[r].1 = ROAD_COLOUR;
            }
        }
        new_tile
    }

    /// The controls of `action` under the configured action set.
    pub fn controls(&self, action: &Action) -> anyhow::Result<Controls> {
        match (self.config.actions.table(), action) {
            (None, Action::Continuous(v)) => {
                anyhow::ensure!(
                    v.len() == 3,
                    "CarRacing: a continuous action is [steer, gas, brake], got {} values",
                    v.len()
                );
                anyhow::ensure!(
                    v.iter().all(|x| x.is_finite()),
                    "CarRacing: action values must be finite, got {v:?}"
                );
                Ok([v[0] as f64, v[1] as f64, v[2] as f64])
            }
            (Some(t), Action::Discrete(i)) => t.get(*i).copied().ok_or_else(|| {
                anyhow::anyhow!(
                    "CarRacing: action {i} is out of range (the action set has {} actions)",
                    t.len()
                )
            }),
            (None, Action::Discrete(i)) => {
                anyhow::bail!("CarRacing: got discrete action {i}, but `actions: Continuous` expects [steer, gas, brake]")
            }
            (Some(t), Action::Continuous(v)) => {
                anyhow::bail!("CarRacing: got continuous action {v:?}, but the action set is discrete ({} actions)", t.len())
            }
        }
    }

    /// One env step without drawing the observation (for action repeat: only the observed
    /// frames need drawing; call [`CarRacing::observation`] afterwards when one is needed).
    pub fn step_controls(&mut self, c: Controls) -> Outcome {
        self.car.steer(-c[0]);
        self.car.gas(c[1]);
        self.car.brake(c[2]);
        // car.step uses the tile sets of the previous contact update ...
        let limits: [f64; 4] = std::array::from_fn(|i| {
            if self.wheel_tiles[i].is_empty() {
                FRICTION_LIMIT * 0.6
            } else {
                FRICTION_LIMIT
            }
        });
        // ... then world.Step updates contacts on the pre-step pose and integrates.
        let wheels: [ConvexPoly; 4] = std::array::from_fn(|i| {
            let (c, a) = self.car.wheel_pose(i);
            wheel_box(c, a)
        });
        let hull = hull_polys(self.car.pos, self.car.angle);
        let new_tile = self.update_contacts(&wheels, &hull);
        let wheel_pos: [Vec2; 4] = std::array::from_fn(|i| self.car.wheel_pose(i).0);
        self.car.step(DT, limits);
        for (i, pos) in wheel_pos.iter().enumerate() {
            let grass = limits[i] < FRICTION_LIMIT;
            self.skid
                .update(i, *pos, self.car.wheels[i].skidding, grass);
        }
        self.t += DT;
        self.steps += 1;
        self.steps_without_new_tile = if new_tile {
            0
        } else {
            self.steps_without_new_tile + 1
        };

        self.reward -= 0.1;
        let mut step_reward = self.reward - self.prev_reward;
        self.prev_reward = self.reward;
        let mut terminated = false;
        let mut info = Info::new();
        if self.tile_visited_count == self.track.len() || self.new_lap {
            terminated = true;
            info.insert("lap_finished".into(), true.into());
        }
        let [x, y] = self.car.pos;
        if self.config.playfield_ends_episode && (x.abs() > PLAYFIELD || y.abs() > PLAYFIELD) {
            terminated = true;
            info.insert("lap_finished".into(), false.into());
            step_reward = -100.0;
        }
        match self.config.variant {
            Variant::Gymnasium => {}
            Variant::Paper => {
                if !terminated && !self.on_track() {
                    terminated = true;
                    info.insert("lap_finished".into(), false.into());
                    info.insert("off_track".into(), true.into());
                    step_reward = self.config.off_track_reward;
                }
            }
            Variant::NoTermination => {
                // The step that leaves the playfield keeps its −100.
                if !terminated && self.steps_without_new_tile > self.config.no_progress_steps {
                    if self.config.no_progress_replaces {
                        step_reward = self.config.no_progress_reward;
                    } else {
                        step_reward += self.config.no_progress_reward;
                    }
                }
            }
        }
        // Gymnasium's TimeLimit sets `truncated` at the limit whether or not the step also
        // terminated.
        let truncated = self
            .config
            .max_episode_steps
            .is_some_and(|m| self.steps >= m);
        self.fill_info(&mut info);
        Outcome {
            reward: step_reward,
            terminated,
            truncated,
            info,
        }
    }

    fn fill_info(&self, info: &mut Info) {
        info.insert("tiles_total".into(), self.track.len().into());
        info.insert("tiles_visited".into(), self.tile_visited_count.into());
        info.insert("hull_x".into(), self.car.pos[0].into());
        info.insert("hull_y".into(), self.car.pos[1].into());
        info.insert("hull_angle".into(), self.car.angle.into());
        info.insert("speed".into(), self.car.speed().into());
        info.insert("on_track".into(), self.on_track().into());
        info.insert("steps".into(), self.steps.into());
    }

    fn scene_into(&mut self, human: bool) -> Obs {
        car_polygons(&self.car, &mut self.car_polys);
        self.skid_lines.clear();
        if human {
            self.skid_lines
                .extend(self.skid.marks().map(|m| (m.points.clone(), m.colour())));
        }
        let scene = Scene {
            hull_pos: self.car.pos,
            hull_angle: self.car.angle,
            t: self.t,
            bg: BG_COLOUR,
            grass: GRASS_COLOUR,
            road: &self.road,
            skid_marks: &self.skid_lines,
            car: &self.car_polys,
            indicators: Indicators {
                speed: self.car.speed(),
                omega: std::array::from_fn(|i| self.car.wheels[i].omega),
                joint0: self.car.wheels[0].joint_angle,
                ang_vel: self.car.ang_vel,
            },
            score: self.reward,
            outlines: self.config.outlines,
        };
        let raster = if human {
            let ss = self.config.render_supersample;
            self.human
                .get_or_insert_with(|| Raster::new(VIDEO_W, VIDEO_H, ss))
        } else {
            &mut self.raster
        };
        draw(raster, &scene, &mut self.scratch);
        let mut data = vec![0u8; raster.width() * raster.height() * 3];
        raster.downsample(&mut data);
        Obs::u8(&[raster.height(), raster.width(), 3], data)
    }

    /// The 96×96×3 state of the current frame.
    pub fn observation(&mut self) -> Obs {
        self.scene_into(false)
    }

    /// The 600×400 human frame of the current state (no skid marks).
    pub fn human_frame(&mut self) -> Obs {
        self.scene_into(true)
    }

    /// Starts an episode like [`Env::reset`] but without drawing the observation.
    pub fn reset_no_obs(&mut self, seed: Option<u64>) -> Info {
        if let Some(s) = seed {
            self.rng = NumpyRng::new(s);
        }
        self.start_episode();
        let mut info = Info::new();
        self.fill_info(&mut info);
        info
    }
}

impl Env for CarRacing {
    fn observation_space(&self) -> Space {
        Space::pixels(&[STATE_SIZE, STATE_SIZE, 3])
    }

    fn action_space(&self) -> Space {
        match self.config.actions.table() {
            // Gymnasium's bounds: steer in [-1, 1], gas and brake in [0, 1].
            None => Space::Box {
                dtype: rlrt_core::DType::F32,
                shape: vec![3],
                low: -1.0,
                high: 1.0,
                elementwise: Some(rlrt_core::ElementBounds {
                    low: vec![-1.0, 0.0, 0.0],
                    high: vec![1.0, 1.0, 1.0],
                }),
            },
            Some(t) => Space::Discrete(t.len()),
        }
    }

    fn reset(&mut self, seed: Option<u64>) -> rlrt_core::Result<(Obs, Info)> {
        let info = self.reset_no_obs(seed);
        Ok((self.observation(), info))
    }

    fn step(&mut self, action: &Action) -> rlrt_core::Result<Step> {
        let c = self.controls(action)?;
        let o = self.step_controls(c);
        Ok(Step {
            obs: self.observation(),
            reward: o.reward,
            terminated: o.terminated,
            truncated: o.truncated,
            info: o.info,
        })
    }

    fn step_unobserved(&mut self, action: &Action) -> rlrt_core::Result<Step> {
        // The physics, contacts and rewards of a step do not depend on drawing; skip it.
        let c = self.controls(action)?;
        let o = self.step_controls(c);
        Ok(Step {
            obs: Obs::u8(&[0, 0, 3], Vec::new()),
            reward: o.reward,
            terminated: o.terminated,
            truncated: o.truncated,
            info: o.info,
        })
    }

    fn current_observation(&mut self) -> rlrt_core::Result<Option<Obs>> {
        Ok(Some(self.observation()))
    }

    fn render(&mut self) -> rlrt_core::Result<Option<Obs>> {
        Ok(Some(self.human_frame()))
    }
}

impl EnvConfig for CarRacingConfig {
    fn build(&self, ctx: &BuildContext<'_>) -> rlrt_core::Result<Box<dyn Env>> {
        Ok(Box::new(CarRacing::with_seed(self.clone(), ctx.seed)?))
    }
}
