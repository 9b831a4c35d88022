//! Whole episodes: random-policy returns against Gymnasium's, and the rules of the variants.

mod common;

use rlrt_carracing::rng::NumpyRng;
use rlrt_carracing::{ActionSet, CarRacing, CarRacingConfig, Variant};
use rlrt_core::{Action, Env};

/// Gymnasium's `Box([-1,0,0],[1,1,1], float32).sample()` from a space seeded with `seed`.
fn box_sample(rng: &mut NumpyRng) -> [f64; 3] {
    let lo = [-1.0, 0.0, 0.0];
    std::array::from_fn(|i| rng.uniform(lo[i], 1.0) as f32 as f64)
}

/// Returns of 20 episodes (seeds 0..20) of Gymnasium's random policy, `action_space.seed(s)`.
fn random_returns(discrete: bool) -> (Vec<f64>, u32, f64) {
    let actions = if discrete {
        ActionSet::Gymnasium5
    } else {
        ActionSet::Continuous
    };
    let mut env = CarRacing::new(CarRacingConfig {
        actions,
        ..Default::default()
    })
    .unwrap();
    let (mut rets, mut terms, mut tiles) = (Vec::new(), 0, 0.0);
    for s in 0..20 {
        env.reset_no_obs(Some(s));
        let mut sampler = NumpyRng::new(s);
        let mut ret = 0.0;
        loop {
            let c = if discrete {
                env.controls(&Action::Discrete(sampler.integers(5) as usize))
                    .unwrap()
            } else {
                box_sample(&mut sampler)
            };
            let o = env.step_controls(c);
            ret += o.reward;
            if o.terminated || o.truncated {
                terms += o.terminated as u32;
                assert_eq!(env.steps(), 1000, "seed {s} ended early");
                break;
            }
        }
        rets.push(ret);
        tiles += env.tiles_visited() as f64 / 20.0;
    }
    (rets, terms, tiles)
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64;
    (m, var.sqrt())
}

#[test]
fn random_policy_returns_match_gymnasium() {
    let m = common::metrics();
    for (discrete, key) in [
        (false, "random_policy_continuous_seeds0_19"),
        (true, "random_policy_discrete_seeds0_19"),
    ] {
        let r = &m[key];
        let (rets, terms, tiles) = random_returns(discrete);
        let (mean, std) = mean_std(&rets);
        let (ref_mean, ref_std) = (
            r["mean_return"].as_f64().unwrap(),
            r["std_return"].as_f64().unwrap(),
        );
        let se = ref_std / (rets.len() as f64).sqrt();
        println!(
            "{key}: mean {mean:.3} std {std:.3} tiles {tiles:.2} (Gymnasium {ref_mean} ± SE {se:.3}, std {ref_std}, tiles {})",
            r["mean_tiles_visited"]
        );
        assert!(
            (mean - ref_mean).abs() <= se,
            "{key}: mean return {mean} vs {ref_mean} ± {se}"
        );
        assert!(
            (std / ref_std - 1.0).abs() < 0.5,
            "{key}: std {std} vs {ref_std}"
        );
        assert_eq!(terms as u64, r["terminated_episodes"].as_u64().unwrap());
    }
}

/// Full gas from the seed-0 start: the car leaves the road on the first bend (Gymnasium: 20
/// tiles, no termination in 250 steps).
fn full_gas_run(
    variant: Variant,
    steps: usize,
) -> (CarRacing, Vec<rlrt_carracing::env::Outcome>, Vec<bool>) {
    let mut env = CarRacing::new(CarRacingConfig {
        variant,
        ..Default::default()
    })
    .unwrap();
    env.reset_no_obs(Some(0));
    let (mut out, mut on) = (Vec::new(), Vec::new());
    for _ in 0..steps {
        let o = env.step_controls([0.0, 1.0, 0.0]);
        on.push(env.on_track());
        let done = o.terminated || o.truncated;
        out.push(o);
        if done {
            break;
        }
    }
    (env, out, on)
}

#[test]
fn gymnasium_variant_does_not_end_off_track() {
    let (_, out, on) = full_gas_run(Variant::Gymnasium, 250);
    assert_eq!(out.len(), 250);
    assert!(on.iter().any(|x| !x), "the car should leave the road");
    assert!(out.iter().all(|o| !o.terminated));
}

#[test]
fn paper_variant_ends_when_no_wheel_touches_a_tile() {
    let (env, out, on) = full_gas_run(Variant::Paper, 250);
    let last = out.last().unwrap();
    assert!(last.terminated && !last.truncated);
    assert_eq!(last.reward, -100.0);
    assert_eq!(last.info["off_track"], true);
    assert!(
        !on[on.len() - 1] && on[..on.len() - 1].iter().all(|&x| x),
        "terminates on the first off-track step"
    );
    assert!(!env.on_track());
}

#[test]
fn no_termination_variant_penalises_after_36_steps_without_a_tile() {
    let (env, out, _) = full_gas_run(Variant::NoTermination, 2000);
    assert_eq!(out.len(), 1000, "runs into the 1000-step limit");
    assert!(out.last().unwrap().truncated && !out.iter().any(|o| o.terminated));
    // Replay the rule: count steps since the last new tile.
    let mut since = 0;
    let mut prev_tiles = 2;
    let mut penalised = 0;
    for o in &out {
        let tiles = o.info["tiles_visited"].as_u64().unwrap();
        since = if tiles > prev_tiles { 0 } else { since + 1 };
        prev_tiles = tiles;
        if since > 36 {
            assert_eq!(o.reward, -1.0);
            penalised += 1;
        } else {
            assert!(o.reward > -1.0);
        }
    }
    assert!(
        penalised > 500,
        "the car spends most of the episode off the road ({penalised})"
    );
    assert!(env.tiles_visited() >= 20);
}

/// Half gas, straight ahead, from the seed-0 start, without a time limit, until the episode
/// ends or `steps` have passed: the outcomes and the hull's largest distance from the centre.
fn drive_away(
    playfield_ends_episode: bool,
    steps: usize,
) -> (Vec<rlrt_carracing::env::Outcome>, f64) {
    let mut env = CarRacing::new(CarRacingConfig {
        variant: Variant::NoTermination,
        max_episode_steps: None,
        playfield_ends_episode,
        ..Default::default()
    })
    .unwrap();
    env.reset_no_obs(Some(0));
    let (mut out, mut far) = (Vec::new(), 0.0f64);
    for _ in 0..steps {
        let o = env.step_controls([0.0, 0.5, 0.0]);
        let (x, y) = (
            o.info["hull_x"].as_f64().unwrap(),
            o.info["hull_y"].as_f64().unwrap(),
        );
        far = far.max(x.abs()).max(y.abs());
        let done = o.terminated || o.truncated;
        out.push(o);
        if done {
            break;
        }
    }
    (out, far)
}

#[test]
fn leaving_the_playfield_ends_the_episode_unless_told_otherwise() {
    let playfield = 2000.0 / 6.0;
    // Half gas keeps the car straight on the grass (full gas spins it): it crosses the edge
    // after about 270 steps.
    let (out, far) = drive_away(true, 2000);
    let last = out.last().unwrap();
    assert!(
        last.terminated,
        "half gas leaves the playfield within 2000 steps: {} steps, {far} m, {:?}",
        out.len(),
        last.info
    );
    assert_eq!(last.reward, -100.0);
    assert!(far > playfield, "{far}");
    // The paper's reading: the car drives on past the edge, and nothing ends the episode.
    let (out, far) = drive_away(false, out.len() + 200);
    assert!(out.iter().all(|o| !o.terminated && !o.truncated));
    assert!(far > playfield + 1.0, "{far}");
    assert!(out.iter().all(|o| o.reward != -100.0));
}

#[test]
fn discrete_sets_are_tables_of_continuous_actions() {
    let mut d = CarRacing::new(CarRacingConfig {
        actions: ActionSet::Gymnasium5,
        ..Default::default()
    })
    .unwrap();
    let mut c = CarRacing::new(CarRacingConfig::default()).unwrap();
    assert_eq!(d.action_space(), rlrt_core::Space::Discrete(5));
    let p = CarRacing::new(CarRacingConfig {
        actions: ActionSet::Paper20,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(p.action_space(), rlrt_core::Space::Discrete(20));
    let (od, _) = d.reset(Some(4)).unwrap();
    let (oc, _) = c.reset(Some(4)).unwrap();
    assert_eq!(od, oc);
    for k in 0..60 {
        let i = [3, 3, 3, 2, 1, 0, 4][k % 7];
        let table = rlrt_carracing::actions::GYMNASIUM5[i];
        let sd = d.step(&Action::Discrete(i)).unwrap();
        let sc = c
            .step(&Action::Continuous(
                table.iter().map(|&v| v as f32).collect(),
            ))
            .unwrap();
        assert!((sd.reward - sc.reward).abs() < 1e-6);
        assert!((d.car().pos[0] - c.car().pos[0]).abs() < 1e-4);
    }
    assert!(d.step(&Action::Discrete(5)).is_err());
    assert!(d.step(&Action::Continuous(vec![0.0, 1.0, 0.0])).is_err());
    assert!(c.step(&Action::Continuous(vec![0.0, 1.0])).is_err());
}

#[test]
fn a_driven_lap_terminates_with_every_tile_visited() {
    // A pure-pursuit driver: steer towards the track point 4 ahead, hold about 15 m/s.
    let mut env = CarRacing::new(CarRacingConfig {
        max_episode_steps: None,
        ..Default::default()
    })
    .unwrap();
    env.reset_no_obs(Some(1));
    let pts: Vec<[f64; 2]> = env.track().points.iter().map(|p| [p.x, p.y]).collect();
    let n = pts.len();
    let mut idx = 0;
    let mut ret = 0.0;
    let mut last = None;
    for _ in 0..20_000 {
        let car = env.car();
        let p = car.pos;
        let d2 = |k: usize| (pts[k % n][0] - p[0]).powi(2) + (pts[k % n][1] - p[1]).powi(2);
        while d2(idx + 1) < d2(idx) {
            idx += 1;
        }
        let t = pts[(idx + 4) % n];
        let fwd = [-car.angle.sin(), car.angle.cos()];
        let dir = [t[0] - p[0], t[1] - p[1]];
        let err = (fwd[0] * dir[1] - fwd[1] * dir[0]).atan2(fwd[0] * dir[0] + fwd[1] * dir[1]);
        let speed = car.speed();
        let steer = (-2.0 * err).clamp(-1.0, 1.0);
        let (gas, brake) = if speed < 15.0 { (0.3, 0.0) } else { (0.0, 0.2) };
        let o = env.step_controls([steer, gas, brake]);
        ret += o.reward;
        if o.terminated || o.truncated {
            last = Some(o);
            break;
        }
    }
    let last = last.expect("the lap ends");
    assert!(last.terminated);
    assert_eq!(last.info["lap_finished"], true);
    assert_eq!(env.tiles_visited(), n);
    // A full lap returns 1000 − 0.1·steps (the reset tiles' reward arrives with the first step).
    let want = 1000.0 - 0.1 * env.steps() as f64;
    assert!((ret - want).abs() < 1e-6, "return {ret} vs {want}");
}

#[test]
fn config_parses_from_ron() {
    let c: CarRacingConfig =
        ron::from_str("(variant: Paper, actions: Paper20, max_episode_steps: Some(500))").unwrap();
    assert_eq!(c.variant, Variant::Paper);
    assert_eq!(c.actions, ActionSet::Paper20);
    assert_eq!(c.max_episode_steps, Some(500));
    assert_eq!(c.supersample, 4);
    let c: CarRacingConfig =
        ron::from_str("(actions: Custom([(0.0, 1.0, 0.0), (-1.0, 0.0, 0.8)]))").unwrap();
    assert_eq!(c.actions.table().unwrap().len(), 2);
    assert!(ron::from_str::<CarRacingConfig>("(variant: Paper, speed: 3)").is_err());
    assert!(CarRacing::new(CarRacingConfig {
        supersample: 0,
        ..Default::default()
    })
    .is_err());
}

#[test]
fn skipping_unobserved_frames_changes_nothing() {
    // Action repeat without drawing the intermediate frames gives the same observation,
    // rewards and state as drawing every frame.
    let mut a = CarRacing::new(CarRacingConfig::default()).unwrap();
    let mut b = CarRacing::new(CarRacingConfig::default()).unwrap();
    a.reset(Some(7)).unwrap();
    b.reset_no_obs(Some(7));
    let mut sampler = NumpyRng::new(7);
    for _ in 0..60 {
        let c = box_sample(&mut sampler);
        let (mut ra, mut rb) = (0.0, 0.0);
        for _ in 0..3 {
            let s = a
                .step(&Action::Continuous(c.iter().map(|&v| v as f32).collect()))
                .unwrap();
            ra += s.reward;
            rb += b.step_controls(c).reward;
            let _ = a.render().unwrap();
        }
        assert_eq!(ra, rb);
        assert_eq!(a.observation(), b.observation());
    }
    assert_eq!(a.car(), b.car());
}
