//! Stage runs built by hand for the crate's unit tests.

use crate::data::{Episode, Provenance, StageRun};

/// A run of stage `g` (directory `d`) with one episode per return in `rets`, each of 100
/// decisions (episode `i`, from 0, starts in decision `100 i` and ends at wall time `i + 1` s),
/// and a warm-up of `warmup` decisions.
pub fn run(rets: &[f64], warmup: u64) -> StageRun {
    StageRun {
        stage: "g".into(),
        dir: "d".into(),
        episodes: rets
            .iter()
            .enumerate()
            .map(|(i, &ret)| Episode {
                episode: (i + 1) as f64,
                env_steps: 100.0 * (i + 1) as f64,
                start_steps: 100.0 * i as f64,
                wall_time_s: (i + 1) as f64,
                ret,
                shaped_return: None,
                frames: None,
                env_time_s: None,
                shaper_time_s: None,
                agent_time_s: None,
            })
            .collect(),
        evals: vec![],
        shaping_log: None,
        provenance: Provenance {
            warmup,
            ..Provenance::default()
        },
        fingerprint: 0,
    }
}

#[test]
fn runs_have_episodes_of_100_decisions() {
    let r = run(&[3.0, 4.0], 150);
    let starts: Vec<f64> = r.episodes.iter().map(|e| e.start_steps).collect();
    let rets: Vec<f64> = r.episodes.iter().map(|e| e.ret).collect();
    assert_eq!((starts, rets), (vec![0.0, 100.0], vec![3.0, 4.0]));
    assert_eq!(r.episodes[1].env_steps, 200.0);
    assert_eq!(r.provenance.warmup, 150);
}
