//! The car against Box2D: Gymnasium's standalone-car manoeuvres and env runs from
//! `ref_metrics.json` (and Box2D trajectories from `reduced_model_compare.json`).

mod common;

use rlrt_carracing::car::{Car, FRICTION_LIMIT};
use rlrt_carracing::{CarRacing, CarRacingConfig};
use serde_json::Value;

const ROAD: [f64; 4] = [FRICTION_LIMIT; 4];
const GRASS: [f64; 4] = [FRICTION_LIMIT * 0.6; 4];

/// Gymnasium's `sa_step`: controls, `car.step`, `world.Step`.
fn sa_step(car: &mut Car, limits: [f64; 4], steer: f64, gas: f64, brake: f64) {
    car.steer(-steer);
    car.gas(gas);
    car.brake(brake);
    car.step(1.0 / 50.0, limits);
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// 250 steps of full gas; speeds and the hull-COM path length.
fn full_gas(car: &mut Car, limits: [f64; 4]) -> (Vec<f64>, f64) {
    let (mut sp, mut d, mut p) = (Vec::new(), 0.0, car.hull_com());
    for _ in 0..250 {
        sa_step(car, limits, 0.0, 1.0, 0.0);
        let q = car.hull_com();
        d += dist(p, q);
        p = q;
        sp.push(car.speed());
    }
    (sp, d)
}

fn close(got: f64, want: f64, rel: f64, what: &str) {
    assert!(
        (got - want).abs() <= rel * want.abs().max(1e-9),
        "{what}: got {got}, Gymnasium {want} (tolerance {rel})"
    );
}

fn straight(limits: [f64; 4], r: &Value) {
    let mut car = Car::at_rest(0.0, 0.0, 0.0);
    let (sp, d) = full_gas(&mut car, limits);
    // Speeds within 1e-4 relative: the reduced model is exact on straight runs.
    close(
        sp[49],
        r["speed_1s"].as_f64().unwrap(),
        1e-4,
        "speed after 1 s",
    );
    close(
        sp[99],
        r["speed_2s"].as_f64().unwrap(),
        1e-4,
        "speed after 2 s",
    );
    close(
        sp[249],
        r["speed_5s"].as_f64().unwrap(),
        1e-4,
        "speed after 5 s",
    );
    close(
        d,
        r["distance_5s_m"].as_f64().unwrap(),
        1e-4,
        "distance in 5 s",
    );
    for (k, v) in r["speeds_steps_1_5"].as_array().unwrap().iter().enumerate() {
        close(
            sp[k],
            v.as_f64().unwrap(),
            1e-4,
            &format!("speed after step {}", k + 1),
        );
    }
    let t999 = sp
        .iter()
        .position(|&s| s >= 99.9)
        .map(|i| (i + 1) as f64 / 50.0)
        .unwrap();
    close(
        t999,
        r["time_to_99.9mps_s"].as_f64().unwrap(),
        1e-9,
        "time to 99.9 m/s",
    );
    close(
        car.wheels[2].omega,
        r["rear_wheel_omega_5s"].as_f64().unwrap(),
        1e-3,
        "rear wheel spin after 5 s",
    );
}

#[test]
fn full_gas_on_road_and_grass() {
    let m = common::metrics();
    straight(ROAD, &m["straight_full_gas_standalone_road"]);
    straight(GRASS, &m["straight_full_gas_standalone_grass"]);
}

#[test]
fn braking_from_top_speed() {
    let m = common::metrics();
    for (limits, key) in [
        (ROAD, "brake_from_top_speed_standalone_road"),
        (GRASS, "brake_from_top_speed_standalone_grass"),
    ] {
        for r in m[key].as_array().unwrap() {
            let brake = r["brake"].as_f64().unwrap();
            let mut car = Car::at_rest(0.0, 0.0, 0.0);
            full_gas(&mut car, limits);
            let (mut d, mut p) = (0.0, car.hull_com());
            let mut steps = 0;
            for i in 0..2000 {
                sa_step(&mut car, limits, 0.0, 0.0, brake);
                let q = car.hull_com();
                d += dist(p, q);
                p = q;
                if car.speed() < 0.1 {
                    steps = i + 1;
                    break;
                }
            }
            close(
                steps as f64 / 50.0,
                r["time_to_0.1mps_s"].as_f64().unwrap(),
                1e-9,
                &format!("{key} {brake}: stop time"),
            );
            close(
                d,
                r["distance_m"].as_f64().unwrap(),
                1e-3,
                &format!("{key} {brake}: stop distance"),
            );
        }
    }
}

#[test]
fn turning_runs() {
    let cmp = common::json("reduced_model_compare.json");
    // Gentle left turn, steer 0.3 gas 0.1: Box2D's speeds after 1, 2, 5 s within 1 %.
    let mut car = Car::at_rest(0.0, 0.0, 0.0);
    let mut sp = Vec::new();
    for _ in 0..250 {
        sa_step(&mut car, ROAD, -0.3, 0.1, 0.0);
        sp.push(car.speed());
    }
    let g = &cmp["gentle_left0.3_gas0.1_road"];
    for (k, key) in [(49, "1s"), (99, "2s"), (249, "5s")] {
        close(
            sp[k],
            g[key]["speed_box2d"].as_f64().unwrap(),
            0.01,
            &format!("gentle turn speed {key}"),
        );
    }
    // Full left lock, gas 0.2 (a spin: chaotic after ~2 s). Speeds after 1 and 2 s within 1 %,
    // then the steady state's character: joint angle at the overshoot plateau, path radius and
    // v/ω within 15 % (Box2D itself is chaotic here: its reduced twin drifts 0.22 rad in 5 s).
    let mut car = Car::at_rest(0.0, 0.0, 0.0);
    let (mut sp, mut pts, mut om) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..250 {
        sa_step(&mut car, ROAD, -1.0, 0.2, 0.0);
        sp.push(car.speed());
        pts.push(car.hull_com());
        om.push(car.ang_vel);
    }
    let t = &cmp["full_left_gas0.2_road"];
    close(
        sp[49],
        t["1s"]["speed_box2d"].as_f64().unwrap(),
        0.01,
        "full lock speed 1 s",
    );
    close(
        sp[99],
        t["2s"]["speed_box2d"].as_f64().unwrap(),
        0.01,
        "full lock speed 2 s",
    );
    let r = &common::metrics()["full_left_gas0.2_standalone_road"];
    close(
        car.wheels[0].joint_angle,
        r["front_joint_angle_5s"].as_f64().unwrap(),
        0.02,
        "front joint angle",
    );
    let v_over_w: f64 = (125..250)
        .map(|k| sp[k] / om[k].abs().max(1e-9))
        .sum::<f64>()
        / 125.0;
    close(
        v_over_w,
        r["v_over_yawrate_last2.5s_m"].as_f64().unwrap(),
        0.15,
        "v / yaw rate",
    );
    close(
        fit_circle(&pts[125..]),
        r["path_radius_fit_last2.5s_m"].as_f64().unwrap(),
        0.15,
        "path radius",
    );
}

/// Radius of the least-squares circle through `pts` (Kåsa fit).
#[allow(clippy::needless_range_loop)]
fn fit_circle(pts: &[[f64; 2]]) -> f64 {
    // Solve [2x 2y 1]·(cx, cy, c) = x² + y² in the least-squares sense (normal equations).
    let mut a = [[0f64; 3]; 3];
    let mut b = [0f64; 3];
    for p in pts {
        let row = [2.0 * p[0], 2.0 * p[1], 1.0];
        let rhs = p[0] * p[0] + p[1] * p[1];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += row[i] * row[j];
            }
            b[i] += row[i] * rhs;
        }
    }
    // Gaussian elimination.
    for i in 0..3 {
        let piv = a[i][i];
        for j in i + 1..3 {
            let f = a[j][i] / piv;
            for k in i..3 {
                a[j][k] -= f * a[i][k];
            }
            b[j] -= f * b[i];
        }
    }
    let mut x = [0f64; 3];
    for i in (0..3).rev() {
        let s: f64 = (i + 1..3).map(|k| a[i][k] * x[k]).sum();
        x[i] = (b[i] - s) / a[i][i];
    }
    (x[2] + x[0] * x[0] + x[1] * x[1]).sqrt()
}

#[test]
fn reset_facts_of_seed0() {
    let m = common::metrics();
    let r = &m["reset_facts_seed0"];
    let mut env = CarRacing::new(CarRacingConfig::default()).unwrap();
    env.reset_no_obs(Some(0));
    assert_eq!(env.track().len() as u64, r["tiles"].as_u64().unwrap());
    assert_eq!(
        env.tiles_visited() as u64,
        r["tiles_visited_after_reset"].as_u64().unwrap()
    );
    let d = env.car().angle - env.track().points[0].beta;
    assert!(
        (d - r["hull_angle_minus_track_beta"].as_f64().unwrap()).abs() < 1.3e-3,
        "hull angle − β = {d}"
    );
    let o = env.step_controls([0.0, 0.0, 0.0]);
    assert!(
        (o.reward - r["first_step_reward"].as_f64().unwrap()).abs() < 1e-6,
        "first reward {}",
        o.reward
    );
}

#[test]
fn initial_pose_projection_over_100_seeds() {
    // Gymnasium's hull angle after reset (tracks_seeds_0_99.json) vs our projection.
    let refs = common::json("tracks_seeds_0_99.json");
    let mut env = CarRacing::new(CarRacingConfig::default()).unwrap();
    let mut max_err = 0f64;
    for r in refs.as_array().unwrap() {
        env.reset_no_obs(Some(r["seed"].as_u64().unwrap()));
        max_err = max_err.max((env.car().angle - r["hull_angle"].as_f64().unwrap()).abs());
        assert_eq!(env.tiles_visited(), 2);
    }
    // The spec measured ≈ 1.3e-3 for this projection; Box2D iterates its position solver instead.
    assert!(max_err < 1.5e-3, "max hull angle error {max_err}");
}

#[test]
fn full_gas_from_the_seed0_start() {
    let m = common::metrics();
    let r = &m["full_gas_straight_env_seed0"];
    let mut env = CarRacing::new(CarRacingConfig::default()).unwrap();
    env.reset_no_obs(Some(0));
    let (mut sp, mut ret) = (Vec::new(), 0.0);
    let (mut d, mut p) = (0.0, env.car().hull_com());
    for _ in 0..250 {
        let o = env.step_controls([0.0, 1.0, 0.0]);
        ret += o.reward;
        let q = env.car().hull_com();
        d += dist(p, q);
        p = q;
        sp.push(env.car().speed());
        assert!(!o.terminated && !o.truncated);
    }
    println!(
        "speeds {} {} {} dist {d} tiles {} return {ret}",
        sp[49],
        sp[99],
        sp[249],
        env.tiles_visited()
    );
    close(
        sp[49],
        r["speed_1s"].as_f64().unwrap(),
        0.01,
        "speed after 1 s",
    );
    close(
        sp[99],
        r["speed_2s"].as_f64().unwrap(),
        0.01,
        "speed after 2 s",
    );
    assert_eq!(
        env.tiles_visited() as u64,
        r["tiles_visited"].as_u64().unwrap()
    );
    close(ret, r["return"].as_f64().unwrap(), 0.01, "return");
    close(d, r["distance_m"].as_f64().unwrap(), 0.01, "distance");
}
