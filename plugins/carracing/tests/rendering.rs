//! The renderer against Gymnasium's frames: the exported seed-0 scenes (drawn from Gymnasium's
//! exact state, so only the rasteriser is measured) and full env runs (dynamics + rendering).

mod common;

use rlrt_carracing::raster::Raster;
use rlrt_carracing::render::{draw, Indicators, Scene, Scratch, WorldPoly};
use rlrt_carracing::{CarRacing, CarRacingConfig};
use rlrt_core::Env;
use serde_json::Value;

fn pt(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

fn rgb(v: &Value) -> [u8; 3] {
    [
        v[0].as_u64().unwrap() as u8,
        v[1].as_u64().unwrap() as u8,
        v[2].as_u64().unwrap() as u8,
    ]
}

/// Draws exported frame `k` of the seed-0 scene.
fn draw_scene_frame(scene: &Value, k: usize, ss: usize, outlines: bool) -> Vec<u8> {
    let f = &scene["frames"][k];
    let road: Vec<([[f64; 2]; 4], [u8; 3])> = scene["road_poly"]
        .as_array()
        .unwrap()
        .iter()
        .zip(f["road_colors"].as_array().unwrap())
        .map(|(p, c)| {
            let p = p.as_array().unwrap();
            ([pt(&p[0]), pt(&p[1]), pt(&p[2]), pt(&p[3])], rgb(c))
        })
        .collect();
    let car: Vec<WorldPoly> = f["car"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| WorldPoly {
            pts: p["pts"].as_array().unwrap().iter().map(pt).collect(),
            colour: rgb(&p["color"]),
        })
        .collect();
    let omega = f["omega"].as_array().unwrap();
    let s = Scene {
        hull_pos: pt(&f["hull_pos"]),
        hull_angle: f["hull_angle"].as_f64().unwrap(),
        t: f["t"].as_f64().unwrap(),
        bg: rgb(&scene["bg"]),
        grass: rgb(&scene["grass"]),
        road: &road,
        skid_marks: &[],
        car: &car,
        indicators: Indicators {
            speed: f["speed"].as_f64().unwrap(),
            omega: std::array::from_fn(|i| omega[i].as_f64().unwrap()),
            joint0: f["joint0"].as_f64().unwrap(),
            ang_vel: f["angvel"].as_f64().unwrap(),
        },
        score: f["reward"].as_f64().unwrap(),
        outlines,
    };
    let mut r = Raster::new(96, 96, ss);
    draw(&mut r, &s, &mut Scratch::default());
    let mut out = vec![0; 96 * 96 * 3];
    r.downsample(&mut out);
    out
}

#[test]
fn exported_scenes_match_gymnasium_frames() {
    let scene = common::json("scene_seed0.json");
    let n = scene["frames"].as_array().unwrap().len();
    for k in 0..n {
        let want = common::frame(&format!("scene_seed0_frame{k}.rgb"));
        let got = draw_scene_frame(&scene, k, 4, false);
        if let Ok(dir) = std::env::var("CARRACING_DUMP") {
            std::fs::write(format!("{dir}/scene{k}.rgb"), &got).unwrap();
        }
        let (all, close_all) = common::frame_diff(&got, &want, 0..96, &|_, _| false);
        let (world, close_world) = common::frame_diff(&got, &want, 0..84, &|_, _| false);
        let (no_text, _) = common::frame_diff(&got, &want, 0..96, &common::score_text);
        println!("frame {k}: mean |Δ| all {all:.3} (≤3: {close_all:.4}), world rows {world:.3} (≤3: {close_world:.4}), without score {no_text:.3}");
        assert!(no_text <= 2.0, "frame {k}: mean abs difference {no_text}");
        // For the record: fewer samples per pixel (the default is 4 × 4).
        for ss in [1, 2] {
            let got = draw_scene_frame(&scene, k, ss, false);
            let (world, close) = common::frame_diff(&got, &want, 0..84, &|_, _| false);
            println!("    supersample {ss}: world rows {world:.3} (≤3: {close:.4})");
        }
        // With anti-aliased outlines (`outlines: true`).
        let got = draw_scene_frame(&scene, k, 4, true);
        let (world_aa, close) = common::frame_diff(&got, &want, 0..84, &|_, _| false);
        println!("    outlines: world rows {world_aa:.3} (≤3: {close:.4})");
        assert!(
            world_aa <= world + 0.01,
            "frame {k}: outlines should not make it worse"
        );
    }
}

#[test]
fn env_frames_match_gymnasium() {
    // ref_metrics.py: seed 0, steps 1-25 full gas, 26-40 steer left 0.6 gas 0.2, 41-50 brake 0.5.
    let mut env = CarRacing::new(CarRacingConfig::default()).unwrap();
    let (obs, _) = env.reset(Some(0)).unwrap();
    let want = common::frame("obs_reset_seed0.rgb");
    let (d, c) = common::frame_diff(obs.as_u8().unwrap(), &want, 0..96, &common::score_text);
    println!("reset frame: mean |Δ| {d:.3}, ≤3: {c:.4}");
    assert!(d <= 2.0, "reset frame mean abs difference {d}");
    let mut with_outlines = CarRacing::new(CarRacingConfig {
        outlines: true,
        ..Default::default()
    })
    .unwrap();
    let (o, _) = with_outlines.reset(Some(0)).unwrap();
    let (d_aa, c_aa) = common::frame_diff(o.as_u8().unwrap(), &want, 0..96, &common::score_text);
    println!("reset frame with outlines: mean |Δ| {d_aa:.3}, ≤3: {c_aa:.4}");
    assert!(
        d_aa <= d,
        "outlines should bring the zoomed-out frame closer"
    );
    let mut last = obs;
    for i in 0..50 {
        let a = if i < 25 {
            [0.0, 1.0, 0.0]
        } else if i < 40 {
            [-0.6, 0.2, 0.0]
        } else {
            [0.0, 0.0, 0.5]
        };
        last = env
            .step(&rlrt_core::Action::Continuous(a.to_vec()))
            .unwrap()
            .obs;
    }
    let m = common::metrics();
    let r = &m["reference_images"];
    let h = r["hull_xy_angle"].as_array().unwrap();
    println!(
        "step 50: hull {:?} angle {} speed {} tiles {} (Gymnasium {h:?} speed {} tiles {})",
        env.car().pos,
        env.car().angle,
        env.car().speed(),
        env.tiles_visited(),
        r["speed"],
        r["tiles_visited"]
    );
    // The 15 steps of hard steering at 25-33 m/s are where the rigid-car model departs from
    // Box2D's jointed wheels (speed 0.9 % low at step 40; reduced_model.py shows the same
    // 0.019 rad and 8 cm): pose tolerances 0.1 m and 0.025 rad.
    let dx = ((env.car().pos[0] - h[0].as_f64().unwrap()).powi(2)
        + (env.car().pos[1] - h[1].as_f64().unwrap()).powi(2))
    .sqrt();
    assert!(dx < 0.1, "hull position off by {dx} m");
    assert!((env.car().angle - h[2].as_f64().unwrap()).abs() < 0.025);
    assert_eq!(
        env.tiles_visited() as u64,
        r["tiles_visited"].as_u64().unwrap()
    );
    let want = common::frame("obs_step50_seed0.rgb");
    if let Ok(dir) = std::env::var("CARRACING_DUMP") {
        std::fs::write(format!("{dir}/step50.rgb"), last.as_u8().unwrap()).unwrap();
    }
    let (d, c) = common::frame_diff(last.as_u8().unwrap(), &want, 0..96, &common::score_text);
    println!("step-50 frame: mean |Δ| {d:.3}, ≤3: {c:.4}");
    assert!(d <= 2.0, "step-50 frame mean abs difference {d}");

    // The 600×400 human frame (Gymnasium's rgb_array, skid marks included),
    // compared on every 4th pixel of every 4th row, score text (x < 70, y ≥ 350) excluded.
    let human = env.render().unwrap().unwrap();
    assert_eq!(human.shape, vec![400, 600, 3]);
    let h = human.as_u8().unwrap();
    if let Ok(dir) = std::env::var("CARRACING_DUMP") {
        std::fs::write(format!("{dir}/human.rgb"), h).unwrap();
    }
    let want = std::fs::read(common::dir().join("render_step50_seed0_sub4.rgb")).unwrap();
    let (mut sum, mut n) = (0u64, 0u64);
    for r in 0..100 {
        for c in 0..150 {
            if r * 4 >= 350 && c * 4 < 70 {
                continue;
            }
            for ch in 0..3 {
                let a = h[((r * 4) * 600 + c * 4) * 3 + ch] as i32;
                let b = want[(r * 150 + c) * 3 + ch] as i32;
                sum += (a - b).unsigned_abs() as u64;
                n += 1;
            }
        }
    }
    let d = sum as f64 / n as f64;
    println!("step-50 human frame: mean |Δ| {d:.3}");
    assert!(d <= 2.0, "human frame mean abs difference {d}");
}

/// `ref_metrics.py`'s pixel classes: green = G ≥ R+50 and G ≥ B+50; black = all channels < 10.
fn green_black(px: &[u8]) -> (f64, f64) {
    let (mut g, mut b) = (0, 0);
    for p in px.chunks_exact(3) {
        let (r, gg, bb) = (p[0] as i32, p[1] as i32, p[2] as i32);
        g += (gg >= r + 50 && gg >= bb + 50) as u32;
        b += (r < 10 && gg < 10 && bb < 10) as u32;
    }
    let n = (px.len() / 3) as f64;
    (g as f64 / n, b as f64 / n)
}

#[test]
fn green_and_black_fractions_over_100_seeds() {
    let m = common::metrics();
    let t = &m["tracks"];
    let mut env = CarRacing::new(CarRacingConfig::default()).unwrap();
    let (mut g0, mut b0, mut g50) = (0.0, 0.0, 0.0);
    for s in 0..100 {
        let (obs, _) = env.reset(Some(s)).unwrap();
        let (g, b) = green_black(obs.as_u8().unwrap());
        g0 += g / 100.0;
        b0 += b / 100.0;
        for _ in 0..49 {
            env.step_controls([0.0, 0.0, 0.0]);
        }
        let obs = env
            .step(&rlrt_core::Action::Continuous(vec![0.0; 3]))
            .unwrap()
            .obs;
        g50 += green_black(&obs.as_u8().unwrap()[..84 * 96 * 3]).0 / 100.0;
    }
    let want = |k: &str| t[k].as_f64().unwrap();
    println!(
        "reset green {g0:.4} black {b0:.4}, step-50 green {g50:.4} (Gymnasium {} {} {})",
        want("reset_obs_green_fraction_mean"),
        want("reset_obs_black_fraction_mean"),
        want("step50_obs_green_fraction_mean_top84rows")
    );
    // Our frames measure about 0.2 % more green pixels than Gymnasium's (with or without the
    // anti-aliased outlines). Tolerance 0.5 % of the frame.
    assert!((g0 - want("reset_obs_green_fraction_mean")).abs() < 0.005);
    assert!((b0 - want("reset_obs_black_fraction_mean")).abs() < 0.005);
    assert!((g50 - want("step50_obs_green_fraction_mean_top84rows")).abs() < 0.005);
}
