//! `rlrt render` records CarRacing episodes as an animated GIF.

mod common;

use common::*;

#[test]
fn render_writes_an_animated_gif_of_the_human_frame() {
    let dir = tempfile::tempdir().unwrap();
    let gif = dir.path().join("car.gif");
    let scenario = root().join("scenarios/dqn-quick.ron");
    let o = rlrt(&[
        "render",
        scenario.to_str().unwrap(),
        "--out",
        gif.to_str().unwrap(),
        "--max-steps",
        "12",
        "--every",
        "3",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("4 frames"), "{out}");
    let bytes = std::fs::read(&gif).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
    let (w, h) = (
        u16::from_le_bytes([bytes[6], bytes[7]]),
        u16::from_le_bytes([bytes[8], bytes[9]]),
    );
    assert_eq!((w, h), (600, 400), "the human-sized frame");
    // A stage that is not in the scenario is a clear error.
    let o = rlrt(&[
        "render",
        scenario.to_str().unwrap(),
        "--out",
        gif.to_str().unwrap(),
        "--run",
        dir.path().to_str().unwrap(),
        "--stage",
        "nope",
    ]);
    assert_user_error(&o, &["no Train stage named `nope`"]);
}

#[test]
fn render_refuses_zero_steps_and_a_stage_without_a_run() {
    let dir = tempfile::tempdir().unwrap();
    let gif = dir.path().join("x.gif");
    let gif = gif.to_str().unwrap();
    let scenario = "scenarios/cartpole-random.ron";
    assert_user_error(
        &rlrt(&["render", scenario, "--out", gif, "--max-steps", "0"]),
        &["--max-steps must be at least 1"],
    );
    assert_user_error(
        &rlrt(&["render", scenario, "--out", gif, "--stage", "train"]),
        &["--stage needs --run"],
    );
}
