//! The Gymnasium plugin, loaded from its library the way `rlrt` loads it, against real
//! Gymnasium envs: CartPole-v1 against rlrt's own CartPole, CarRacing-v3 through DQN and the LPSA
//! smoke pipeline, and the errors a scenario gets for a wrong id, bad kwargs or a missing package.
//!
//! They need a Python with `gymnasium[box2d]` (the active virtual environment or `RLRT_PYTHON`).
//! Without one each test says so and passes; with `RLRT_REQUIRE_GYMNASIUM=1` (CI's Python block)
//! that is a failure.

use rlrt_cartpole::{CartPole, CartPoleConfig};
use rlrt_core::component::with_registry;
use rlrt_core::context::{NoArtifacts, NoProgress};
use rlrt_core::{Action, BuildContext, Component, Env, EnvConfig, Registry, Space};
use rlrt_host::runner::{self, RunOptions, Silent};
use rlrt_host::{scenario, session};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::OnceLock;

/// The host registry with the plugin loaded (from this test's `deps/`, where cargo built it).
fn registry() -> &'static Registry {
    static REGISTRY: OnceLock<&'static Registry> = OnceLock::new();
    REGISTRY.get_or_init(|| {
        let mut r = session::builtin_registry();
        session::load_plugins(&["gymnasium".to_string()], &[], &mut r)
            .unwrap_or_else(|e| panic!("the plugin library did not load: {e:#}"));
        Box::leak(Box::new(r))
    })
}

/// Whether the environment is to be treated as broken when Gymnasium cannot be used.
fn required() -> bool {
    std::env::var_os("RLRT_REQUIRE_GYMNASIUM").is_some_and(|v| v == "1")
}

/// Parses an env component; `Err` is the message `rlrt check` would print.
fn parse(text: &str) -> Result<Component<dyn EnvConfig>, String> {
    with_registry(registry(), || scenario::ron_options().from_str(text)).map_err(|e| e.to_string())
}

/// Whether a message says that Python or Gymnasium is missing (not that the plugin is wrong).
fn is_missing_python(msg: &str) -> bool {
    msg.contains("could not be run")
        || msg.contains("is missing a package")
        || msg.contains("but the Gymnasium plugin embeds Python")
}

/// True when the tests can run; false (with a note) when no Python with Gymnasium is found.
fn gymnasium_available() -> bool {
    // Built where no shared libpython was found (the build script warned): nothing can run.
    if env!("RLRT_GYMNASIUM_LINKED") != "1" {
        assert!(
            !required(),
            "RLRT_REQUIRE_GYMNASIUM=1, but the plugin was built without libpython"
        );
        eprintln!("skipped: the plugin was built without libpython");
        return false;
    }
    static AVAILABLE: OnceLock<Result<(), String>> = OnceLock::new();
    let found = AVAILABLE.get_or_init(|| match parse(r#"Gymnasium(id: "CartPole-v1")"#) {
        Ok(_) => Ok(()),
        Err(e) if is_missing_python(&e) => Err(e),
        Err(e) => panic!("CartPole-v1 did not check: {e}"),
    });
    match found {
        Ok(()) => true,
        Err(e) if required() => panic!("RLRT_REQUIRE_GYMNASIUM=1, but: {e}"),
        Err(e) => {
            eprintln!("skipped: no Python with gymnasium ({e})");
            false
        }
    }
}

fn build(text: &str, seed: u64) -> Box<dyn Env> {
    let c = parse(text).unwrap_or_else(|e| panic!("{text}: {e}"));
    let tmp = std::env::temp_dir();
    let ctx = BuildContext {
        seed,
        stage_dir: &tmp,
        artifacts: &NoArtifacts,
        progress: &NoProgress,
    };
    c.config
        .build(&ctx)
        .unwrap_or_else(|e| panic!("{text}: {e:#}"))
}

fn state(obs: &rlrt_core::Obs) -> [f64; 4] {
    let v = obs.as_f32().expect("CartPole observes f32");
    std::array::from_fn(|i| v[i] as f64)
}

/// A seeded random action stream (a small LCG: reproducible, no extra crate).
fn random_actions(seed: u64) -> impl FnMut() -> usize {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 33) & 1) as usize
    }
}

/// The balancing controller of the CartPole fixture's long episodes.
fn balance(s: [f64; 4]) -> usize {
    (s[2] + 0.5 * s[3] + 0.01 * s[0] + 0.1 * s[1] > 0.0) as usize
}

/// `Gymnasium(id: "CartPole-v1")` and rlrt's `CartPole()` from the same start and the same
/// actions: the same rewards and termination flags, states equal to f32 rounding for every step
/// (each started from Gymnasium's previous state), and whole rollouts that agree for 100 steps.
#[test]
fn cartpole_v1_through_the_plugin_equals_rlrt_cartpole() {
    if !gymnasium_available() {
        return;
    }
    let mut gym = build(r#"Gymnasium(id: "CartPole-v1")"#, 0);
    assert_eq!(gym.action_space(), Space::Discrete(2));
    assert_eq!(gym.observation_space().shape(), &[4]);
    let mut long = 0;
    for seed in 0..8u64 {
        let controlled = seed >= 6;
        let mut next_random = random_actions(seed);
        let (obs, _) = gym.reset(Some(seed)).unwrap();
        // Gymnasium's reset draws the start from NumPy's generator: same seed, same start.
        let (again, _) = gym.reset(Some(seed)).unwrap();
        assert_eq!(obs, again, "reset(seed={seed}) is not reproducible");
        let mut rollout = CartPole::new(CartPoleConfig::default(), 0);
        rollout.set_state(state(&obs));
        let mut single = CartPole::new(CartPoleConfig::default(), 0);
        let mut prev = state(&obs);
        for t in 1..=500 {
            let a = Action::Discrete(if controlled {
                balance(prev)
            } else {
                next_random()
            });
            let g = gym.step(&a).unwrap();
            let next = state(&g.obs);
            single.set_state(prev);
            let s = single.step(&a).unwrap();
            for i in 0..4 {
                let want = s.obs.as_f32().unwrap()[i] as f64;
                assert!(
                    (next[i] - want).abs() <= 1e-6 * (1.0 + want.abs()),
                    "seed {seed} step {t}: {next:?} vs rlrt {:?}",
                    s.obs
                );
            }
            assert_eq!(g.reward, s.reward, "seed {seed} step {t}");
            assert_eq!(g.terminated, s.terminated, "seed {seed} step {t}");
            // rlrt's CartPole truncates at its 500-step limit, Gymnasium's TimeLimit at 500.
            assert_eq!(
                g.truncated,
                t == 500 && !g.terminated,
                "seed {seed} step {t}"
            );
            if t <= 100 {
                let r = rollout.step(&a).unwrap();
                let got = state(&r.obs);
                for i in 0..4 {
                    assert!(
                        (got[i] - next[i]).abs() < 1e-4,
                        "seed {seed} step {t}: {got:?} vs {next:?}"
                    );
                }
                assert_eq!(
                    (r.terminated, r.truncated),
                    (g.terminated, g.truncated),
                    "seed {seed} step {t}"
                );
            }
            prev = next;
            if g.terminated || g.truncated {
                long += (t == 500) as usize;
                break;
            }
        }
    }
    assert_eq!(
        long, 2,
        "both controlled episodes must reach the 500-step limit"
    );
}

/// make's own keyword (`max_episode_steps`) and rlrt's `max_steps` truncate alike.
#[test]
fn truncation_is_kept_apart_from_termination() {
    if !gymnasium_available() {
        return;
    }
    let mut gym = build(
        r#"Gymnasium(id: "CartPole-v1", kwargs: {"max_episode_steps": 20})"#,
        0,
    );
    let (obs, _) = gym.reset(Some(3)).unwrap();
    let mut ours = CartPole::new(CartPoleConfig { max_steps: 20 }, 0);
    ours.set_state(state(&obs));
    let mut prev = state(&obs);
    for t in 1..=20 {
        let a = Action::Discrete(balance(prev));
        let (g, r) = (gym.step(&a).unwrap(), ours.step(&a).unwrap());
        assert_eq!(
            (g.terminated, g.truncated),
            (r.terminated, r.truncated),
            "step {t}"
        );
        assert_eq!((g.terminated, g.truncated), (false, t == 20), "step {t}");
        prev = state(&g.obs);
    }
}

/// CarRacing-v3 (discrete): 96×96×3 byte images, 5 actions, seeded tracks, a 600×400 render
/// frame, and an unseeded first reset that is the build seed's episode.
#[test]
fn carracing_v3_gives_byte_images_and_seeded_tracks() {
    if !gymnasium_available() {
        return;
    }
    let spec = r#"Gymnasium(id: "CarRacing-v3", kwargs: {"continuous": false})"#;
    let mut env = build(spec, 7);
    assert_eq!(env.observation_space(), Space::pixels(&[96, 96, 3]));
    assert_eq!(env.action_space(), Space::Discrete(5));
    let (first, _) = env.reset(None).unwrap();
    let (seeded, _) = env.reset(Some(7)).unwrap();
    assert_eq!(
        first, seeded,
        "the first unseeded reset must use the build seed"
    );
    let mut a = Vec::new();
    for _ in 0..60 {
        a.push(env.step(&Action::Discrete(3)).unwrap().obs);
    }
    let (_, _) = env.reset(Some(7)).unwrap();
    for (t, want) in a.iter().enumerate() {
        assert_eq!(
            &env.step(&Action::Discrete(3)).unwrap().obs,
            want,
            "step {t} after the same seed"
        );
    }
    let (other, _) = env.reset(Some(8)).unwrap();
    assert_ne!(other, first, "another seed, another track");
    let frame = env
        .render()
        .unwrap()
        .expect("CarRacing draws rgb_array frames");
    assert_eq!(frame.shape, vec![400, 600, 3]);
    // The continuous version: a Box action with per-element bounds (steer, gas, brake).
    let cont = build(r#"Gymnasium(id: "CarRacing-v3")"#, 0);
    let b = cont.action_space().element_bounds().unwrap();
    assert_eq!((b.low, b.high), (vec![-1.0, 0.0, 0.0], vec![1.0, 1.0, 1.0]));
}

/// Two CarRacing-v3 envs stepped from two threads at once give the frames each gives alone: the
/// plugin runs one env call of the process at a time (Python threads stepping two CarRacing
/// instances of one interpreter render different frames for the same seed and actions).
#[test]
fn two_envs_stepped_from_two_threads_give_the_frames_of_one() {
    if !gymnasium_available() {
        return;
    }
    let spec = r#"Gymnasium(id: "CarRacing-v3", kwargs: {"continuous": false})"#;
    let play = |seed: u64| {
        let mut env = build(spec, seed);
        env.reset(Some(seed)).unwrap();
        (0..40)
            .map(|t| env.step(&Action::Discrete(1 + t % 4)).unwrap().obs)
            .collect::<Vec<_>>()
    };
    let alone = play(11);
    let together = std::thread::scope(|s| {
        let other = s.spawn(|| play(12));
        let mine = play(11);
        other.join().unwrap();
        mine
    });
    assert!(
        alone == together,
        "frames differ when another env steps at the same time"
    );
}

/// A wrong id, a bad keyword and an unsupported space are scenario errors with a way out.
#[test]
fn wrong_configs_are_errors_that_say_what_to_do() {
    if !gymnasium_available() {
        return;
    }
    let e = parse(r#"Gymnasium(id: "CartPol-v1")"#).unwrap_err();
    assert!(
        e.contains("unknown Gymnasium id `CartPol-v1`") && e.contains("CartPole"),
        "{e}"
    );
    let e = parse(r#"Gymnasium(id: "CartPole-v1", kwargs: {"colour": "red"})"#).unwrap_err();
    assert!(e.contains("colour") && e.contains("gymnasium.make"), "{e}");
    let e = parse(r#"Gymnasium(id: "not_a_module_anywhere:Foo-v0")"#).unwrap_err();
    assert!(e.contains("not_a_module_anywhere"), "{e}");
    let e = parse(r#"Gymnasium(id: "Blackjack-v1")"#).unwrap_err();
    assert!(
        e.contains("Tuple") && e.contains("FlattenObservation"),
        "{e}"
    );
    let e = parse(r#"Gymnasium(id: "")"#).unwrap_err();
    assert!(e.contains("`id` must name"), "{e}");
    let e = parse(r#"Gymnasium(id: "CartPole-v1", seed: 3)"#).unwrap_err();
    assert!(e.contains("seed"), "{e}");
}

/// Runs scenario `text` in-process into a temporary directory and returns the run directory.
fn run_scenario(text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scenario.ron");
    std::fs::write(&path, text).unwrap();
    let s = session::open_text(&path, text.to_string()).unwrap_or_else(|e| panic!("{e:#}"));
    let out = dir.path().join("run");
    let stop = AtomicBool::new(false);
    let opts = RunOptions {
        stop: &stop,
        events: &Silent,
        cache: None,
        accept_unverified: false,
    };
    let statuses = runner::run_repetition(&s.scenario, s.scenario.seed, &out, &opts)
        .unwrap_or_else(|e| panic!("{e:#}"));
    assert!(statuses.iter().all(|s| s.completed), "{statuses:?}");
    (dir, out)
}

fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

/// `scenarios/dqn-quick.ron` with its env replaced by `Gymnasium(id: "CarRacing-v3", kwargs:
/// {"continuous": false})` runs end to end — collect, VAE, DQN on the quick scenario's view
/// (ActionRepeat, Grayscale, FrameStack) — with every stage cut to a tiny size.
#[test]
fn carracing_v3_trains_in_the_dqn_quick_scenario() {
    if !gymnasium_available() {
        return;
    }
    let quick = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/dqn-quick.ron");
    let text = std::fs::read_to_string(&quick).unwrap();
    let sets = [
        r#"plugins=["gymnasium", "vae", "dqn", "lpsa"]"#,
        r#"env=Gymnasium(id: "CarRacing-v3", kwargs: {"continuous": false})"#,
        "stages.frames.steps=300",
        "stages.vae.model.batches=3",
        "stages.vae.model.batch=16",
        "stages.ground.budget=Steps(120)",
        "stages.ground.agent.warmup_steps=40",
        "stages.ground.agent.replay_capacity=1000",
    ]
    .map(String::from);
    let text = rlrt_host::overrides::apply(&text, &sets).unwrap_or_else(|e| panic!("{e:#}"));
    let (_dir, out) = run_scenario(&text);
    let rows = csv_rows(&out.join("ground/episodes.csv"));
    assert!(!rows.is_empty(), "no episode row");
    let status = std::fs::read_to_string(out.join("ground/status.json")).unwrap();
    assert!(status.contains("\"env_steps\": 120"), "{status}");
    assert!(out.join("ground/checkpoint/agent").exists());
}

/// The LPSA smoke pipeline (collect → VAE → abstract agent → shaped DQN) on a Gymnasium image env.
#[test]
fn lpsa_smoke_pipeline_runs_on_a_gymnasium_image_env() {
    if !gymnasium_available() {
        return;
    }
    let (_dir, out) = run_scenario(
        r#"Scenario(
    plugins: ["gymnasium", "vae", "dqn", "lpsa"],
    seed: 0,
    env: Gymnasium(id: "CarRacing-v3", kwargs: {"continuous": false, "max_episode_steps": 120}),
    stages: [
        Collect(name: "frames", policy: Random, steps: 300, view: [Resize(64, 64)]),
        Fit(name: "vae", data: "frames", model: Vae(latent: 32, batch: 16, batches: 5, log_every: 1)),
        Train(
            name: "abstract",
            view: [ActionRepeat(3), Resize(64, 64), Encode("vae"), FrameStack(4)],
            agent: Dqn(batch_size: 16, warmup_steps: 20, replay_capacity: 1000, hidden: [64]),
            budget: Episodes(2),
        ),
        Train(
            name: "ground",
            view: [ActionRepeat(3), Grayscale(), FrameStack(4)],
            agent: Dqn(batch_size: 8, warmup_steps: 20, replay_capacity: 1000),
            shaper: Lpsa(abstraction: "vae", values: "abstract", omega: 2.5e-3),
            budget: Episodes(2),
        ),
    ],
)"#,
    );
    for f in [
        "frames/frames.rlds",
        "vae/vae.safetensors",
        "abstract/checkpoint/agent",
        "ground/checkpoint/agent",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let rows = csv_rows(&out.join("ground/episodes.csv"));
    assert_eq!(rows.len(), 2, "{rows:?}");
}
