//! `Dqn(...)` configuration: the defaults are the paper's Table 1, every out-of-range value is a
//! clear error, unknown or ill-typed fields are rejected when the scenario is parsed, and the
//! scenario file parses and validates.

use rlrt_core::{AgentConfig, Validate};
use rlrt_dqn::DqnConfig;

/// Parses `Dqn(...)` as the scenario parser hands it to the plugin (the struct name is the
/// registered component name, not the Rust type's).
fn parse(text: &str) -> Result<DqnConfig, ron::error::SpannedError> {
    ron::from_str(text.strip_prefix("Dqn").unwrap_or(text))
}

#[test]
fn defaults_are_table_1_of_the_paper() {
    let c = DqnConfig::default();
    assert_eq!(c.learning_rate, 4e-4);
    assert_eq!(c.gamma, 0.95);
    assert_eq!(c.tau, 0.01);
    assert_eq!(c.target_update_every, 1);
    assert_eq!((c.epsilon_start, c.epsilon_end), (0.1, 0.01));
    assert_eq!(c.batch_size, 128);
    assert_eq!(c.warmup_steps, 10_000);
    assert_eq!(c.huber_delta, 1.0);
    assert!(c.validate().is_ok());
    assert_eq!(c.gamma(), Some(0.95));
    // `Dqn()` in a scenario is exactly the defaults.
    assert_eq!(parse("Dqn()").unwrap(), c);
}

/// The default configuration with `change` made to it.
fn with(change: impl FnOnce(&mut DqnConfig)) -> DqnConfig {
    let mut c = DqnConfig::default();
    change(&mut c);
    c
}

#[test]
fn out_of_range_values_are_errors_that_name_the_field() {
    let cases: Vec<(&str, DqnConfig)> = vec![
        ("gamma", with(|c| c.gamma = 1.5)),
        ("gamma", with(|c| c.gamma = -0.1)),
        ("learning_rate", with(|c| c.learning_rate = -1e-3)),
        ("learning_rate", with(|c| c.learning_rate = f64::NAN)),
        ("tau", with(|c| c.tau = 0.0)),
        ("tau", with(|c| c.tau = 1.5)),
        ("epsilon_start", with(|c| c.epsilon_start = 2.0)),
        ("epsilon_end", with(|c| c.epsilon_end = -0.5)),
        ("batch_size", with(|c| c.batch_size = 0)),
        ("replay_capacity", with(|c| c.replay_capacity = 100)),
        ("train_freq", with(|c| c.train_freq = 0)),
        ("target_update_every", with(|c| c.target_update_every = 0)),
        ("max_grad_norm", with(|c| c.max_grad_norm = Some(0.0))),
        ("huber_delta", with(|c| c.huber_delta = 0.0)),
        ("hidden", with(|c| c.hidden = vec![64, 0])),
        ("log_every", with(|c| c.log_every = 0)),
    ];
    for (field, cfg) in cases {
        let err = cfg.validate().expect_err(field);
        assert!(
            err.contains(field),
            "message for {field} does not name it: {err}"
        );
    }
}

#[test]
fn gamma_and_tau_of_one_without_clipping_with_double_dqn_are_valid() {
    assert!(DqnConfig {
        max_grad_norm: None,
        double_dqn: true,
        tau: 1.0,
        gamma: 1.0,
        ..Default::default()
    }
    .validate()
    .is_ok());
}

#[test]
fn parse_errors_for_negative_sizes_wrong_types_and_unknown_fields() {
    let err = parse("Dqn(batch_size: -1)").unwrap_err().to_string();
    assert!(
        err.contains("-1") || err.to_lowercase().contains("expected"),
        "{err}"
    );
    let err = parse("Dqn(gama: 0.9)").unwrap_err().to_string();
    assert!(err.contains("gama") && err.contains("gamma"), "{err}");
    let err = parse("Dqn(gamma: \"high\")").unwrap_err().to_string();
    assert!(!err.is_empty());
    let c = parse("Dqn(gamma: 0.99, hidden: [64, 64], max_grad_norm: None)").unwrap();
    assert_eq!(
        (c.gamma, c.hidden, c.max_grad_norm, c.batch_size),
        (0.99, vec![64, 64], None, 128)
    );
}

#[test]
fn the_cartpole_scenario_agent_parses_and_validates() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/cartpole-dqn.ron"
    ))
    .unwrap();
    let start = text
        .find("agent: Dqn(")
        .expect("the scenario has a Dqn agent")
        + "agent: ".len();
    let end = start + text[start..].find("),").expect("the Dqn(...) closes") + 1;
    let cfg = parse(&text[start..end]).unwrap();
    cfg.validate().unwrap();
    assert_eq!(cfg.gamma, 0.99);
}

#[test]
fn precision_defaults_to_f32_and_parses_bf16() {
    assert_eq!(DqnConfig::default().precision, rlrt_nn::Precision::F32);
    let c = parse("Dqn(precision: Bf16)").unwrap();
    assert_eq!(c.precision, rlrt_nn::Precision::Bf16);
    assert_eq!(c.update_config().precision, rlrt_nn::Precision::Bf16);
    let err = parse("Dqn(precision: Fp8)").unwrap_err().to_string();
    assert!(err.contains("Fp8"), "{err}");
}
