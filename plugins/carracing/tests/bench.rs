//! The benchmark's records (a short run, without the Python reference).

#[test]
fn bench_records_name_carracing_and_steps_per_s() {
    let recs = rlrt_carracing::bench::run_with(0.2, false).unwrap();
    assert_eq!(recs.len(), 3);
    for r in &recs {
        assert_eq!(r.bench, "env");
        assert!(
            r.metric.contains("carracing") && r.metric.contains("steps_per_s"),
            "{}",
            r.metric
        );
        assert_eq!(r.unit, "steps/s");
        assert!(r.value > 100.0, "{} = {}", r.metric, r.value);
        assert!(r.reference.is_none());
    }
}
