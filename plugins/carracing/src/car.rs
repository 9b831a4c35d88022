//! The car: Gymnasium's `car_dynamics.Car` reduced to one rigid body.
//!
//! Gymnasium simulates a hull and four wheel bodies joined by revolute joints in Box2D. The
//! wheels weigh 0.06 kg against the hull's 7.06 kg and the joints are stiff, so the whole car
//! moves as one rigid body carrying the wheels' masses; every wheel applies Gymnasium's
//! slip-force model at its anchor. Steering joints are integrated kinematically with Box2D 2.3's
//! limit behaviour (the 0.42 rad overshoot), and Box2D's per-step clamps (2 m and π/2 rad per
//! step) are kept. Against Box2D this reproduces straight gas/brake runs to 1e-4 m/s (see the
//! crate's tests and the book page).

use crate::track::{sign, Vec2};

/// Drawing units to metres.
pub const SIZE: f64 = 0.02;
/// Engine power (Gymnasium's `ENGINE_POWER`).
pub const ENGINE_POWER: f64 = 100_000_000.0 * SIZE * SIZE;
/// Moment of inertia of a wheel's spin.
pub const WHEEL_MOMENT_OF_INERTIA: f64 = 4000.0 * SIZE * SIZE;
/// Friction limit on road (grass: 0.6 of it).
pub const FRICTION_LIMIT: f64 = 1_000_000.0 * SIZE * SIZE;
/// Wheel radius in drawing units.
pub const WHEEL_R: f64 = 27.0;
/// Wheel half-width in drawing units.
pub const WHEEL_W: f64 = 14.0;
/// Wheel anchors in drawing units (FL, FR, RL, RR).
pub const WHEELPOS: [Vec2; 4] = [[-55.0, 80.0], [55.0, 80.0], [-55.0, -82.0], [55.0, -82.0]];
/// Front spoiler.
pub const HULL_POLY1: [Vec2; 4] = [[-60.0, 130.0], [60.0, 130.0], [60.0, 110.0], [-60.0, 110.0]];
/// Nose.
pub const HULL_POLY2: [Vec2; 4] = [[-15.0, 120.0], [15.0, 120.0], [20.0, 20.0], [-20.0, 20.0]];
/// Body.
pub const HULL_POLY3: [Vec2; 8] = [
    [25.0, 20.0],
    [50.0, -10.0],
    [50.0, -40.0],
    [20.0, -90.0],
    [-20.0, -90.0],
    [-50.0, -40.0],
    [-50.0, -10.0],
    [-25.0, 20.0],
];
/// Rear spoiler.
pub const HULL_POLY4: [Vec2; 4] = [
    [-50.0, -120.0],
    [50.0, -120.0],
    [50.0, -90.0],
    [-50.0, -90.0],
];

/// Hull mass as Box2D computes it from the four polygons (kg; overlaps count twice).
pub const HULL_MASS: f64 = 7.06;
/// Hull rotational inertia about its body origin, as Box2D reports it (float32).
pub const HULL_INERTIA_ORIGIN: f64 = 18.260364532470703;
/// Hull centre of mass in the hull frame (m).
pub const HULL_COM: Vec2 = [0.0, -0.0825309];
/// Mass of one wheel body (kg).
pub const WHEEL_MASS: f64 = 0.06048;
/// Rotational inertia of one wheel body about its centre.
pub const WHEEL_INERTIA: f64 = 0.0074592;
/// Slip force per m/s of slip (N·s/m).
pub const SLIP_GAIN: f64 = 205_000.0 * SIZE * SIZE;
/// Angular speed removed by the brakes per step per unit of brake (rad/s).
pub const BRAKE_FORCE: f64 = 15.0;
/// Steering joint limit (rad).
pub const STEER_LIMIT: f64 = 0.4;
/// Box2D's angular slop (2°).
const ANGULAR_SLOP: f64 = 2.0 / 180.0 * std::f64::consts::PI;
/// Box2D's maximum angular position correction per step (8°).
const MAX_ANGULAR_CORRECTION: f64 = 8.0 / 180.0 * std::f64::consts::PI;
/// Box2D's maximum translation per step (m).
const MAX_TRANSLATION: f64 = 2.0;
/// Box2D's maximum rotation per step (rad).
const MAX_ROTATION: f64 = 0.5 * std::f64::consts::PI;

/// `R(a)·v`.
pub fn rotate(a: f64, v: Vec2) -> Vec2 {
    let (s, c) = a.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// The per-wheel state Gymnasium keeps outside Box2D, plus the steering joint angle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Wheel {
    /// Steering joint angle (wheel angle − hull angle), rad.
    pub joint_angle: f64,
    /// Wheel spin (rad/s).
    pub omega: f64,
    /// Visual rotation phase (rad).
    pub phase: f64,
    /// Throttle in `[0, 1]` (rear wheels only).
    pub gas: f64,
    /// Brake (no clipping, as in Gymnasium).
    pub brake: f64,
    /// Steering target (front wheels only).
    pub steer: f64,
    /// The wheel's slip force exceeded twice its friction limit in the last step (Gymnasium
    /// then draws skid marks).
    pub skidding: bool,
    rate: f64,
}

/// The car as one rigid body.
#[derive(Debug, Clone, PartialEq)]
pub struct Car {
    /// Hull body origin (what the camera follows and the playfield check uses).
    pub pos: Vec2,
    /// Hull angle (rad).
    pub angle: f64,
    /// Velocity of the car's centre of mass.
    pub vel: Vec2,
    /// Angular velocity (rad/s).
    pub ang_vel: f64,
    /// The wheels (FL, FR, RL, RR).
    pub wheels: [Wheel; 4],
}

/// Mass properties of the rigid car, derived from Box2D's hull and wheel properties.
#[derive(Debug, Clone, Copy)]
struct Mass {
    total: f64,
    /// Centre of mass in the hull frame.
    com: Vec2,
    /// Inertia about `com`.
    inertia: f64,
}

fn anchor(i: usize) -> Vec2 {
    [WHEELPOS[i][0] * SIZE, WHEELPOS[i][1] * SIZE]
}

fn mass() -> Mass {
    let total = HULL_MASS + 4.0 * WHEEL_MASS;
    let mut com = [HULL_MASS * HULL_COM[0], HULL_MASS * HULL_COM[1]];
    for i in 0..4 {
        com[0] += WHEEL_MASS * anchor(i)[0];
        com[1] += WHEEL_MASS * anchor(i)[1];
    }
    com = [com[0] / total, com[1] / total];
    let hull_c = HULL_INERTIA_ORIGIN - HULL_MASS * (HULL_COM[0].powi(2) + HULL_COM[1].powi(2));
    let mut inertia =
        hull_c + HULL_MASS * ((HULL_COM[0] - com[0]).powi(2) + (HULL_COM[1] - com[1]).powi(2));
    for i in 0..4 {
        let a = anchor(i);
        inertia += WHEEL_INERTIA + WHEEL_MASS * ((a[0] - com[0]).powi(2) + (a[1] - com[1]).powi(2));
    }
    Mass {
        total,
        com,
        inertia,
    }
}

impl Car {
    /// A car at rest with its hull origin at `(x, y)` and angle `angle`, in the pose Box2D's
    /// first step projects Gymnasium's car into.
    ///
    /// Gymnasium places the wheels at the *unrotated* anchor offsets, so the joints start
    /// violated and the first `world.Step` pulls hull and wheels together. We reproduce that with
    /// the mass-weighted projection: the hull pose minimising
    /// `m_h|c − c0|² + I_h(θ − β)² + Σ m_w|anchor_i(c, θ) − wheel_i|²`; the wheels keep angle
    /// `angle`, so the joints start at `angle − θ`.
    pub fn new(angle: f64, x: f64, y: f64) -> Car {
        let i_hull_c =
            HULL_INERTIA_ORIGIN - HULL_MASS * (HULL_COM[0].powi(2) + HULL_COM[1].powi(2));
        let lc_w = rotate(angle, HULL_COM);
        let c0 = [x + lc_w[0], y + lc_w[1]];
        let wheel_at: [Vec2; 4] = std::array::from_fn(|i| [x + anchor(i)[0], y + anchor(i)[1]]);
        let hull_mass_sum = HULL_MASS + 4.0 * WHEEL_MASS;
        // For a given θ, the optimal COM is a weighted mean; returns (objective, COM).
        let eval = |th: f64| -> (f64, Vec2) {
            let rel: [Vec2; 4] = std::array::from_fn(|i| {
                let a = anchor(i);
                rotate(th, [a[0] - HULL_COM[0], a[1] - HULL_COM[1]])
            });
            let mut c = [HULL_MASS * c0[0], HULL_MASS * c0[1]];
            for i in 0..4 {
                c[0] += WHEEL_MASS * (wheel_at[i][0] - rel[i][0]);
                c[1] += WHEEL_MASS * (wheel_at[i][1] - rel[i][1]);
            }
            c = [c[0] / hull_mass_sum, c[1] / hull_mass_sum];
            let mut f = HULL_MASS * ((c[0] - c0[0]).powi(2) + (c[1] - c0[1]).powi(2))
                + i_hull_c * (th - angle).powi(2);
            for i in 0..4 {
                f += WHEEL_MASS
                    * ((c[0] + rel[i][0] - wheel_at[i][0]).powi(2)
                        + (c[1] + rel[i][1] - wheel_at[i][1]).powi(2));
            }
            (f, c)
        };
        // Golden-section search of the (smooth, unimodal near β) objective in θ.
        let (mut lo, mut hi) = (angle - 0.2, angle + 0.2);
        let g = (5f64.sqrt() - 1.0) / 2.0;
        for _ in 0..80 {
            let a = hi - g * (hi - lo);
            let b = lo + g * (hi - lo);
            if eval(a).0 < eval(b).0 {
                hi = b;
            } else {
                lo = a;
            }
        }
        let th = 0.5 * (lo + hi);
        let c = eval(th).1;
        let lc = rotate(th, HULL_COM);
        let mut car = Car {
            pos: [c[0] - lc[0], c[1] - lc[1]],
            angle: th,
            vel: [0.0, 0.0],
            ang_vel: 0.0,
            wheels: [Wheel::default(); 4],
        };
        for w in car.wheels.iter_mut() {
            w.joint_angle = angle - th;
        }
        car
    }

    /// A car at rest exactly at `(x, y)`, `angle`, joints at 0 (no initial projection: for
    /// Gymnasium's standalone-car measurements, which start at angle 0).
    pub fn at_rest(angle: f64, x: f64, y: f64) -> Car {
        Car {
            pos: [x, y],
            angle,
            vel: [0.0, 0.0],
            ang_vel: 0.0,
            wheels: [Wheel::default(); 4],
        }
    }

    /// Sets the front wheels' steering target (Gymnasium's `car.steer(s)`: positive turns left).
    pub fn steer(&mut self, s: f64) {
        self.wheels[0].steer = s;
        self.wheels[1].steer = s;
    }

    /// Throttle on the rear wheels: clipped to `[0, 1]`, rising at most 0.1 per step.
    pub fn gas(&mut self, g: f64) {
        let g = g.clamp(0.0, 1.0);
        for w in &mut self.wheels[2..] {
            let diff = (g - w.gas).min(0.1);
            w.gas += diff;
        }
    }

    /// Brake on all wheels (≥ 0.9 locks them).
    pub fn brake(&mut self, b: f64) {
        for w in &mut self.wheels {
            w.brake = b;
        }
    }

    /// The car's centre of mass in world coordinates.
    pub fn com(&self) -> Vec2 {
        let c = rotate(self.angle, mass().com);
        [self.pos[0] + c[0], self.pos[1] + c[1]]
    }

    /// The hull's own centre of mass in world coordinates (Gymnasium's `hull.worldCenter`).
    pub fn hull_com(&self) -> Vec2 {
        let c = rotate(self.angle, HULL_COM);
        [self.pos[0] + c[0], self.pos[1] + c[1]]
    }

    /// Velocity of the hull's own centre of mass (Gymnasium's `hull.linearVelocity`).
    pub fn hull_velocity(&self) -> Vec2 {
        let m = mass();
        let r = rotate(self.angle, [HULL_COM[0] - m.com[0], HULL_COM[1] - m.com[1]]);
        [
            self.vel[0] - self.ang_vel * r[1],
            self.vel[1] + self.ang_vel * r[0],
        ]
    }

    /// Speed of the hull's centre of mass (the indicator's `true_speed`), m/s.
    pub fn speed(&self) -> f64 {
        let v = self.hull_velocity();
        (v[0] * v[0] + v[1] * v[1]).sqrt()
    }

    /// World centre and angle of wheel `i`.
    pub fn wheel_pose(&self, i: usize) -> (Vec2, f64) {
        let a = rotate(self.angle, anchor(i));
        (
            [self.pos[0] + a[0], self.pos[1] + a[1]],
            self.angle + self.wheels[i].joint_angle,
        )
    }

    /// One physics step of `dt` seconds: Gymnasium's `car.step(dt)` followed by `world.Step`.
    /// `friction_limit[i]` is wheel `i`'s limit (400 on road, 240 on grass).
    pub fn step(&mut self, dt: f64, friction_limit: [f64; 4]) {
        let m = mass();
        let com = self.com();
        let mut force = [0.0f64; 2];
        let mut torque = 0.0f64;
        let mut motor = [0.0f64; 4];
        for i in 0..4 {
            let pos = self.wheel_pose(i).0;
            let w = &mut self.wheels[i];
            let err = w.steer - w.joint_angle;
            motor[i] = sign(err) * (50.0 * err.abs()).min(3.0);
            let ang = self.angle + w.joint_angle;
            let (s, c) = ang.sin_cos();
            let forw = [-s, c];
            let side = [c, s];
            let r = [pos[0] - com[0], pos[1] - com[1]];
            let vel = [
                self.vel[0] - self.ang_vel * r[1],
                self.vel[1] + self.ang_vel * r[0],
            ];
            let vf = forw[0] * vel[0] + forw[1] * vel[1];
            let vs = side[0] * vel[0] + side[1] * vel[1];
            w.omega += dt * ENGINE_POWER * w.gas / WHEEL_MOMENT_OF_INERTIA / (w.omega.abs() + 5.0);
            if w.brake >= 0.9 {
                w.omega = 0.0;
            } else if w.brake > 0.0 {
                let dir = -sign(w.omega);
                let mut val = BRAKE_FORCE * w.brake;
                if val.abs() > w.omega.abs() {
                    val = w.omega.abs();
                }
                w.omega += dir * val;
            }
            w.phase += w.omega * dt;
            let vr = w.omega * WHEEL_R * SIZE;
            let mut f = (-vf + vr) * SLIP_GAIN;
            let mut p = -vs * SLIP_GAIN;
            let total = (f * f + p * p).sqrt();
            let limit = friction_limit[i];
            w.skidding = total.abs() > 2.0 * limit;
            if total.abs() > limit {
                f = f / total * limit;
                p = p / total * limit;
            }
            w.omega -= dt * f * WHEEL_R * SIZE / WHEEL_MOMENT_OF_INERTIA;
            let fi = [p * side[0] + f * forw[0], p * side[1] + f * forw[1]];
            force[0] += fi[0];
            force[1] += fi[1];
            torque += r[0] * fi[1] - r[1] * fi[0];
        }
        self.vel[0] += dt * force[0] / m.total;
        self.vel[1] += dt * force[1] / m.total;
        self.ang_vel += dt * torque / m.inertia;
        // Steering joints: the motor drives the joint rate unless the limit blocks it.
        let mut d_rate = 0.0;
        for (i, w) in self.wheels.iter_mut().enumerate() {
            let mut rate = motor[i];
            if (w.joint_angle >= STEER_LIMIT && rate > 0.0)
                || (w.joint_angle <= -STEER_LIMIT && rate < 0.0)
            {
                rate = 0.0;
            }
            d_rate += rate - w.rate;
            w.rate = rate;
        }
        // Angular-momentum reaction of the wheels' yaw-rate change on the body.
        self.ang_vel -= WHEEL_INERTIA * d_rate / m.inertia;
        // Box2D's per-step clamps.
        let t = dt * (self.vel[0] * self.vel[0] + self.vel[1] * self.vel[1]).sqrt();
        if t > MAX_TRANSLATION {
            let k = MAX_TRANSLATION / t;
            self.vel = [self.vel[0] * k, self.vel[1] * k];
        }
        if (dt * self.ang_vel).abs() > MAX_ROTATION {
            self.ang_vel *= MAX_ROTATION / (dt * self.ang_vel).abs();
        }
        // Integrate about the centre of mass.
        let com = [com[0] + dt * self.vel[0], com[1] + dt * self.vel[1]];
        self.angle += dt * self.ang_vel;
        let c = rotate(self.angle, m.com);
        self.pos = [com[0] - c[0], com[1] - c[1]];
        for w in self.wheels.iter_mut() {
            let limit_active = w.joint_angle.abs() >= STEER_LIMIT;
            w.joint_angle += dt * w.rate;
            if limit_active {
                if w.joint_angle > STEER_LIMIT {
                    w.joint_angle -= (w.joint_angle - STEER_LIMIT - ANGULAR_SLOP)
                        .clamp(0.0, MAX_ANGULAR_CORRECTION);
                } else if w.joint_angle < -STEER_LIMIT {
                    w.joint_angle += (-w.joint_angle - STEER_LIMIT - ANGULAR_SLOP)
                        .clamp(0.0, MAX_ANGULAR_CORRECTION);
                }
            }
        }
    }
}
