//! Stage runs built by hand for the crate's unit tests.

use crate::agents::Agent;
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

/// A run of stage `a` (directory `d`, seed `seed`, ActionRepeat 2) with one episode per return
/// in `rets`, each of 10 decisions that take `step_time` s apiece, half of it in the env and a
/// fifth in the agent.
pub fn timed_run(rets: &[f64], step_time: f64, seed: u64) -> StageRun {
    StageRun {
        stage: "a".into(),
        dir: "d".into(),
        episodes: rets
            .iter()
            .enumerate()
            .map(|(i, &ret)| Episode {
                episode: (i + 1) as f64,
                env_steps: 10.0 * (i + 1) as f64,
                start_steps: 10.0 * i as f64,
                wall_time_s: step_time * 10.0 * (i + 1) as f64,
                ret,
                shaped_return: None,
                frames: None,
                env_time_s: Some(step_time * 5.0),
                shaper_time_s: None,
                agent_time_s: Some(step_time * 2.0),
            })
            .collect(),
        evals: Vec::new(),
        shaping_log: None,
        provenance: Provenance {
            seed: Some(seed),
            action_repeat: 2,
            ..Provenance::default()
        },
        fingerprint: seed,
    }
}

/// The agent `label` (`<scenario>/<stage>`) with repetitions `reps`.
pub fn agent(label: &str, reps: Vec<StageRun>) -> Agent {
    let (scenario, stage) = label.split_once('/').expect("a label <scenario>/<stage>");
    Agent {
        label: label.into(),
        scenario: scenario.into(),
        stage: stage.into(),
        reps,
    }
}

/// Two agents with timed runs of 11 episodes, seeds 0 and 1: `x/a` (returns 0, 1, …, 10 at
/// 0.01 s a decision, then 10 throughout at 0.03 s) and `y/a` (1 throughout, then 2, both at
/// 0.01 s).
pub fn two_agents() -> [Agent; 2] {
    let ramp: Vec<f64> = (0..=10).map(f64::from).collect();
    [
        agent(
            "x/a",
            vec![timed_run(&ramp, 0.01, 0), timed_run(&[10.0; 11], 0.03, 1)],
        ),
        agent(
            "y/a",
            vec![
                timed_run(&[1.0; 11], 0.01, 0),
                timed_run(&[2.0; 11], 0.01, 1),
            ],
        ),
    ]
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

#[test]
fn agents_split_their_labels() {
    let [x, y] = two_agents();
    assert_eq!((x.scenario.as_str(), x.stage.as_str()), ("x", "a"));
    assert_eq!(y.label, "y/a");
    assert_eq!(x.reps[0].episodes[10].ret, 10.0);
    assert_eq!(x.reps[1].episodes[10].wall_time_s, 3.3);
}
