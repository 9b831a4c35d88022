//! The LPSA shaper on hand-built abstractions and value functions: the formula on a 3-state chain,
//! caching of potentials, the stack it values, the γ check, and policy invariance on a tabular MDP.

use rlrt_core::context::NoProgress;
use rlrt_core::{
    Abstraction, ActMode, Action, Agent, Artifacts, BuildContext, Metrics, Obs, Result, ShapeInput,
    Shaper, ShaperConfig, ShaperContext, Space, Transition,
};
use rlrt_lpsa::{AbstractView, Lpsa, LpsaConfig};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// `Z`: a one-byte observation (the state's index) to the latent `[index]`.
struct IndexAbstraction;

impl Abstraction for IndexAbstraction {
    fn input_space(&self) -> Space {
        Space::pixels(&[1])
    }
    fn latent_dim(&self) -> usize {
        1
    }
    fn encode(&mut self, batch: &[Obs]) -> Result<Vec<Vec<f32>>> {
        Ok(batch
            .iter()
            .map(|o| vec![o.as_u8().unwrap()[0] as f32])
            .collect())
    }
}

/// `V` of a latent stack.
type ValueFn = Box<dyn Fn(&[f32]) -> f64 + Send>;

/// An "abstract agent" whose `V` is a given function of the latent stack; counts its calls.
struct TableAgent {
    v: ValueFn,
    calls: Arc<AtomicUsize>,
}

impl Agent for TableAgent {
    fn act(&mut self, _: &Obs, _: ActMode) -> Result<Action> {
        Ok(Action::Discrete(0))
    }
    fn observe(&mut self, _: &Transition<'_>) -> Result<()> {
        Ok(())
    }
    fn learn(&mut self) -> Result<Option<Metrics>> {
        Ok(None)
    }
    fn values(&mut self, batch: &[Obs]) -> Result<Option<Vec<f64>>> {
        self.calls.fetch_add(batch.len(), Ordering::SeqCst);
        Ok(Some(
            batch
                .iter()
                .map(|o| (self.v)(o.as_f32().unwrap()))
                .collect(),
        ))
    }
    fn save(&self, _: &Path) -> Result<()> {
        Ok(())
    }
    fn load(&mut self, _: &Path) -> Result<()> {
        Ok(())
    }
}

fn state(i: u8) -> Obs {
    Obs::u8(&[1], vec![i])
}

/// An LPSA shaper with `V(stack) = table[last latent]`, stack 1.
fn chain_shaper(
    table: Vec<f64>,
    omega: f64,
    gamma: f64,
    log: Option<&Path>,
) -> (Lpsa, Arc<AtomicUsize>) {
    let calls = Arc::new(AtomicUsize::new(0));
    let agent = TableAgent {
        v: Box::new(move |z| table[*z.last().unwrap() as usize]),
        calls: calls.clone(),
    };
    let view = AbstractView::new(Box::new(IndexAbstraction), &Space::pixels(&[1]), 1).unwrap();
    (
        Lpsa::new(omega, gamma, view, Box::new(agent), log).unwrap(),
        calls,
    )
}

fn step(shaper: &mut Lpsa, s: u8, s2: u8, reward: f64, terminated: bool, truncated: bool) -> f64 {
    shaper
        .shape(&ShapeInput {
            obs: &state(s),
            action: &Action::Discrete(0),
            reward,
            next_obs: &state(s2),
            terminated,
            truncated,
        })
        .unwrap()
}

#[test]
fn three_state_chain_by_hand() {
    // V = 10, 20, 30; ω = 0.5, so Φ = 5, 10, 15; γ = 0.9.
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("shaping.csv");
    let (mut shaper, calls) = chain_shaper(vec![10.0, 20.0, 30.0], 0.5, 0.9, Some(&log));

    // Episode 1: 0 → 1 → 2, and 2 is terminal.
    shaper.begin_episode(&state(0)).unwrap();
    let f1 = step(&mut shaper, 0, 1, -1.0, false, false);
    assert!(
        (f1 - (0.9 * 10.0 - 5.0)).abs() < 1e-12,
        "F(0→1) = γΦ(1) − Φ(0) = 4, got {f1}"
    );
    let f2 = step(&mut shaper, 1, 2, -1.0, true, false);
    assert!(
        (f2 - (0.0 - 10.0)).abs() < 1e-12,
        "F(1→terminal) = 0 − Φ(1) = −10, got {f2}"
    );
    // Φ(0), Φ(1): the terminal state is never valued, and Φ(1) was not computed twice.
    assert_eq!(calls.load(Ordering::SeqCst), 2);

    // Episode 2: 0 → 1 → 2, cut short by a time limit: 2 keeps its potential.
    shaper.begin_episode(&state(0)).unwrap();
    assert!((step(&mut shaper, 0, 1, 0.5, false, false) - 4.0).abs() < 1e-12);
    let f3 = step(&mut shaper, 1, 2, 0.5, false, true);
    assert!(
        (f3 - (0.9 * 15.0 - 10.0)).abs() < 1e-12,
        "F(1→2 truncated) = 3.5, got {f3}"
    );
    assert_eq!(calls.load(Ordering::SeqCst), 2 + 3, "Φ(0), Φ(1), Φ(2)");

    // Episode 3 (no steps: not logged), then the log is flushed on drop.
    shaper.begin_episode(&state(1)).unwrap();
    assert_eq!(shaper.potential(&state(2)).unwrap(), Some(15.0));
    drop(shaper);
    let text = std::fs::read_to_string(&log).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(
        rows,
        [
            "episode,length,return,shaping,shaping_ratio,start_potential",
            // Σ F = 4 − 10 = −6 over a return of −2: ratio −3.
            "1,2,-2,-6,-3,5",
            // Σ F = 4 + 3.5 = 7.5 over a return of 1.
            "2,2,1,7.5,7.5,5",
        ]
    );
}

#[test]
fn shaper_values_the_stack_of_the_last_k_latents() {
    // k = 2 and V(stack) = 100·oldest + newest: shows which latents are stacked, in which order.
    let calls = Arc::new(AtomicUsize::new(0));
    let agent = TableAgent {
        v: Box::new(|z| {
            assert_eq!(z.len(), 2);
            100.0 * z[0] as f64 + z[1] as f64
        }),
        calls: calls.clone(),
    };
    let view = AbstractView::new(Box::new(IndexAbstraction), &Space::pixels(&[1]), 2).unwrap();
    let mut shaper = Lpsa::new(1.0, 1.0, view, Box::new(agent), None).unwrap();
    shaper.begin_episode(&state(3)).unwrap(); // stack [3, 3]: Φ = 303
    assert_eq!(step(&mut shaper, 3, 5, 0.0, false, false), 305.0 - 303.0); // [3, 5]
    assert_eq!(step(&mut shaper, 5, 7, 0.0, false, false), 507.0 - 305.0); // [5, 7]
    shaper.begin_episode(&state(1)).unwrap(); // a new episode refills: [1, 1]
    assert_eq!(step(&mut shaper, 1, 2, 0.0, false, false), 102.0 - 101.0);
}

/// Earlier stages' outputs for `LpsaConfig::build`: the index abstraction and a table agent.
struct FakeArtifacts;

impl Artifacts for FakeArtifacts {
    fn stage_dir(&self, stage: &str) -> Result<PathBuf> {
        Ok(PathBuf::from(stage))
    }
    fn abstraction(&self, stage: &str) -> Result<Box<dyn Abstraction>> {
        rlrt_core::anyhow::ensure!(stage == "vae", "no stage `{stage}`");
        Ok(Box::new(IndexAbstraction))
    }
    fn agent(&self, stage: &str) -> Result<Box<dyn Agent>> {
        rlrt_core::anyhow::ensure!(stage == "abstract", "no stage `{stage}`");
        Ok(Box::new(TableAgent {
            v: Box::new(|z| z.iter().map(|&x| x as f64).sum()),
            calls: Arc::default(),
        }))
    }
}

fn build(config: &LpsaConfig, agent_gamma: Option<f64>, dir: &Path) -> Result<Box<dyn Shaper>> {
    let ctx = ShaperContext {
        observation_space: &Space::pixels(&[1]),
        agent_gamma,
        build: BuildContext {
            seed: 0,
            stage_dir: dir,
            artifacts: &FakeArtifacts,
            progress: &NoProgress,
        },
    };
    config.build(&ctx)
}

#[test]
fn gamma_comes_from_the_agent_and_a_mismatch_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let base = LpsaConfig {
        omega: 1.0,
        frame_stack: 1,
        log: false,
        ..LpsaConfig::default()
    };
    // Taken from the agent: F(1 → 2) = 0.5·2 − 1.
    let mut s = build(&base, Some(0.5), dir.path()).unwrap();
    s.begin_episode(&state(1)).unwrap();
    let f = s
        .shape(&ShapeInput {
            obs: &state(1),
            action: &Action::Discrete(0),
            reward: 0.0,
            next_obs: &state(2),
            terminated: false,
            truncated: false,
        })
        .unwrap();
    assert_eq!(f, 0.0);
    // Set explicitly and equal: fine. Different: refused, naming both.
    let same = LpsaConfig {
        gamma: Some(0.5),
        ..base.clone()
    };
    assert!(build(&same, Some(0.5), dir.path()).is_ok());
    let other = LpsaConfig {
        gamma: Some(0.99),
        ..base.clone()
    };
    let err = build(&other, Some(0.95), dir.path())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("0.99") && err.contains("0.95"), "{err}");
    // An agent without γ needs it set.
    assert!(build(&base, None, dir.path()).is_err());
    assert_eq!(other.resolve_gamma(None).unwrap(), 0.99);
    // A missing stage is reported with the shaper's field.
    let missing = LpsaConfig {
        values: "nope".into(),
        ..base
    };
    let err = format!(
        "{:#}",
        build(&missing, Some(0.5), dir.path()).err().unwrap()
    );
    assert!(err.contains("nope"), "{err}");
}

#[test]
fn config_defaults_and_validation() {
    use rlrt_core::Validate;
    let c = LpsaConfig::default();
    assert_eq!((c.omega, c.gamma, c.frame_stack), (2.5e-3, None, 4));
    assert_eq!(
        (c.abstraction.as_str(), c.values.as_str()),
        ("vae", "abstract")
    );
    assert!(c.validate().is_ok());
    assert!(LpsaConfig {
        gamma: Some(1.5),
        ..c.clone()
    }
    .validate()
    .is_err());
    assert!(LpsaConfig {
        omega: f64::NAN,
        ..c.clone()
    }
    .validate()
    .is_err());
    assert!(LpsaConfig {
        frame_stack: 0,
        ..c
    }
    .validate()
    .is_err());
}

/// A slippery corridor of 6 cells: 0 is a pit and 5 the goal (both terminal); actions left and
/// right move as intended with probability 0.8, the other way otherwise. Reward −0.04 per step,
/// −1 into the pit, +1 into the goal.
struct Corridor;

impl Corridor {
    const N: usize = 6;
    const GAMMA: f64 = 0.9;
    fn terminal(s: usize) -> bool {
        s == 0 || s == Self::N - 1
    }
    /// `(probability, next state, reward)` for action `a` (0 left, 1 right) in `s`.
    fn outcomes(s: usize, a: usize) -> [(f64, usize, f64); 2] {
        let (intended, other) = if a == 0 {
            (s - 1, s + 1)
        } else {
            (s + 1, s - 1)
        };
        let r = |s2: usize| match s2 {
            0 => -1.0,
            s2 if s2 == Self::N - 1 => 1.0,
            _ => -0.04,
        };
        [(0.8, intended, r(intended)), (0.2, other, r(other))]
    }
}

/// Q* by value iteration, with `bonus(s, s')` added to every reward.
fn value_iteration(bonus: &dyn Fn(usize, usize) -> f64) -> Vec<[f64; 2]> {
    let mut q = vec![[0.0f64; 2]; Corridor::N];
    for _ in 0..2000 {
        let v: Vec<f64> = (0..Corridor::N)
            .map(|s| {
                if Corridor::terminal(s) {
                    0.0
                } else {
                    q[s][0].max(q[s][1])
                }
            })
            .collect();
        for (s, qs) in q
            .iter_mut()
            .enumerate()
            .filter(|(s, _)| !Corridor::terminal(*s))
        {
            for (a, qa) in qs.iter_mut().enumerate() {
                *qa = Corridor::outcomes(s, a)
                    .iter()
                    .map(|&(p, s2, r)| p * (r + bonus(s, s2) + Corridor::GAMMA * v[s2]))
                    .sum();
            }
        }
    }
    q
}

fn greedy(q: &[[f64; 2]]) -> Vec<usize> {
    (1..Corridor::N - 1)
        .map(|s| usize::from(q[s][1] > q[s][0]))
        .collect()
}

#[test]
fn potential_based_shaping_keeps_the_optimal_policy_of_a_tabular_mdp() {
    // Abstract values that point the wrong way (high near the pit): shaping must not matter.
    let v = vec![0.0, 900.0, 300.0, -200.0, 50.0, -700.0];
    let omega = 0.01;
    let (mut shaper, _) = chain_shaper(v.clone(), omega, Corridor::GAMMA, None);
    // F(s, s') from the real shaper: a fresh episode at s, one step to s'.
    let mut f = vec![vec![0.0; Corridor::N]; Corridor::N];
    for (s, row) in f.iter_mut().enumerate().take(Corridor::N - 1).skip(1) {
        for s2 in [s - 1, s + 1] {
            shaper.begin_episode(&state(s as u8)).unwrap();
            row[s2] = step(
                &mut shaper,
                s as u8,
                s2 as u8,
                0.0,
                Corridor::terminal(s2),
                false,
            );
        }
    }
    let plain = value_iteration(&|_, _| 0.0);
    let shaped = value_iteration(&|s, s2| f[s][s2]);
    assert_eq!(greedy(&plain), vec![1, 1, 1, 1], "the goal is to the right");
    assert_eq!(greedy(&shaped), greedy(&plain));
    // Ng et al.: Q_shaped(s, a) = Q(s, a) − Φ(s).
    for s in 1..Corridor::N - 1 {
        for a in 0..2 {
            let want = plain[s][a] - omega * v[s];
            assert!(
                (shaped[s][a] - want).abs() < 1e-9,
                "Q'({s},{a}) = {}, want {want}",
                shaped[s][a]
            );
        }
    }
    // Without γ (ω·(V(s') − V(s)), as one public repository computes it) the same potentials do
    // change the policy: the test can tell shaping that is potential-based from shaping that is not.
    let phi = |s: usize| {
        if Corridor::terminal(s) {
            0.0
        } else {
            omega * v[s]
        }
    };
    let no_gamma = value_iteration(&|s, s2| phi(s2) - phi(s));
    assert_ne!(greedy(&no_gamma), greedy(&plain));
}
