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
    let actions = if discrete { ActionSet::Gymnasium5 } else { ActionSet::Continuous };
    let mut env = CarRacing::new(CarRacingConfig { actions, ..Default::default() }).unwrap();
    let (mut rets, mut terms, mut tiles) = (Vec::new(), 0, 0.0);
    for s in 0..20 {
        env.reset_no_obs(Some(s));
        let mut sampler = NumpyRng::new(s);
        let mut ret = 0.0;
        loop {
            let c = if discrete {
                env.controls(&Action::Discrete(sampler.integers(5) as usize)).unwrap()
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
    for (discrete, key) in [(false, "random_policy_continuous_seeds0_19"), (true, "random_policy_discrete_seeds0_19")] {
        let r = &m[key];
        let (rets, terms, tiles) = random_returns(discrete);
        let (mean, std) = mean_std(&rets);
        let (ref_mean, ref_std) = (r["mean_return"].as_f64().unwrap(), r["std_return"].as_f64().unwrap());
        let se = ref_std / (rets.len() as f64).sqrt();
        println!(
            "{key}: mean {mean:.3} std {std:.3} tiles {tiles:.2} (Gymnasium {ref_mean} ± SE {se:.3}, std {ref_std}, tiles {})",
            r["mean_tiles_visited"]
        );
        assert!((mean - ref_mean).abs() <= se, "{key}: mean return {mean} vs {ref_mean} ± {se}");
        assert!((std / ref_std - 1.0).abs() < 0.5, "{key}: std {std} vs {ref_std}");
        assert_eq!(terms as u64, r["terminated_episodes"].as_u64().unwrap());
    }
}
