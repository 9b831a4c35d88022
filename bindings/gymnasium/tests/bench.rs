//! `rlrt bench gymnasium` gives its records (at a tenth of a second per measurement: this checks
//! the records, it measures nothing). Skips as tests/gymnasium.rs does without a Python.

use rlrt_host::session;

#[test]
fn the_benchmark_reports_steps_per_s_and_the_overhead_for_both_envs() {
    // The only test of this binary, so no other thread reads the environment meanwhile.
    std::env::set_var("RLRT_GYMNASIUM_BENCH_SECONDS", "0.1");
    let required = std::env::var_os("RLRT_REQUIRE_GYMNASIUM").is_some_and(|v| v == "1");
    if env!("RLRT_GYMNASIUM_LINKED") != "1" {
        assert!(
            !required,
            "RLRT_REQUIRE_GYMNASIUM=1, but the plugin was built without libpython"
        );
        return eprintln!("skipped: the plugin was built without libpython");
    }
    let mut r = session::builtin_registry();
    session::load_plugins(&["gymnasium".to_string()], &[], &mut r).unwrap();
    let bench = r.benchmarks.iter().find(|b| b.name == "gymnasium").unwrap();
    let records = match (bench.run)() {
        Ok(r) => r,
        Err(e) if required => panic!("{e:#}"),
        Err(e) => return eprintln!("skipped: {e:#}"),
    };
    if records.is_empty() && !required {
        return eprintln!("skipped: no Python with gymnasium[box2d]");
    }
    let metrics: Vec<&str> = records.iter().map(|r| r.metric.as_str()).collect();
    assert_eq!(
        metrics,
        [
            "cartpole_steps_per_s",
            "cartpole_bridge_overhead_us_per_step",
            "carracing_steps_per_s",
            "carracing_bridge_overhead_us_per_step"
        ]
    );
    for r in records.iter().step_by(2) {
        assert!(r.value > 0.0 && r.reference.unwrap() > 0.0, "{r:?}");
    }
}
