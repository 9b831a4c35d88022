"""TensorBoard's own event reader loads the scalars of a Train stage's episodes.csv and eval.csv,
also after the run is killed (SIGKILL) and resumed: one event file, no lost or duplicated points.

Runs the rlrt binary that `cargo build` or `cargo test` left in target/ (or $RLRT_BIN)."""

import csv
import os
import pathlib
import signal
import subprocess
import time

import numpy as np
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

ROOT = pathlib.Path(__file__).resolve().parents[2]

# episodes.csv / eval.csv column -> tag
EPISODE_TAGS = {
    "return": "rollout/episode_return",
    "length": "rollout/episode_length",
    "steps_per_s": "time/fps",
    "loss": "train/loss",
    "epsilon": "train/epsilon",
    "mean_q": "train/mean_q",
}
EVAL_TAGS = {
    "mean_return": "eval/mean_reward",
    "std_return": "eval/std_reward",
    "min_return": "eval/min_reward",
    "max_return": "eval/max_reward",
    "mean_length": "eval/mean_ep_length",
}


def rlrt_binary() -> pathlib.Path:
    """$RLRT_BIN, else the newest of target/{debug,release}/rlrt."""
    if os.environ.get("RLRT_BIN"):
        return pathlib.Path(os.environ["RLRT_BIN"])
    built = [p for p in (ROOT / "target/debug/rlrt", ROOT / "target/release/rlrt") if p.exists()]
    assert built, "no rlrt binary in target/: run `cargo build` first (or set RLRT_BIN)"
    return max(built, key=lambda p: p.stat().st_mtime)


def rlrt(args, tmp, **kw):
    binary = rlrt_binary()
    env = dict(os.environ, RLRT_PLUGIN_PATH=str(binary.parent), RLRT_CACHE=str(tmp / "cache"))
    return subprocess.Popen([str(binary), *args], env=env, cwd=ROOT, **kw)


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def scalars(stage):
    acc = EventAccumulator(str(stage))
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def expected(table, tags):
    """What the events must hold: (step, float32 value) per tag, empty cells left out."""
    out = {}
    for column, tag in tags.items():
        points = [
            (int(r["env_steps"]), float(np.float32(float(r[column]))))
            for r in table
            if r[column] != ""
        ]
        if points:
            out[tag] = points
    return out


def check(stage):
    events = scalars(stage)
    episodes, evals = rows(stage / "episodes.csv"), rows(stage / "eval.csv")
    want = {**expected(episodes, EPISODE_TAGS), **expected(evals, EVAL_TAGS)}
    assert want, "the tables have rows"
    for tag, points in want.items():
        assert events.get(tag) == points, tag
    returns = [float(r["return"]) for r in episodes]
    means = [np.mean(returns[max(0, i - 99) : i + 1]) for i in range(len(returns))]
    got = [v for _, v in events["rollout/ep_rew_mean"]]
    assert np.allclose(got, np.float32(means), rtol=1e-6), "SB3's 100-episode mean"
    assert len(list(stage.glob("events.out.tfevents.*"))) == 1
    return len(episodes)


SETS = [
    "stages.train.checkpoint_every=3",
    "stages.train.eval=Eval(every_episodes: 5, episodes: 2)",
    "stages.train.agent.warmup_steps=300",
    "stages.train.agent.batch_size=32",
    "stages.train.agent.hidden=[32, 32]",
    "stages.train.agent.replay_capacity=5000",
]


def run_args(out, episodes):
    args = ["run", "scenarios/cartpole-dqn.ron", "--out", str(out)]
    for s in [f"stages.train.budget=Episodes({episodes})", *SETS]:
        args += ["--set", s]
    return args


def test_tensorboard_reads_what_episodes_csv_holds(tmp_path):
    out = tmp_path / "run"
    p = rlrt(run_args(out, 30), tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err.decode()
    assert check(out / "train") == 30


def test_tensorboard_after_a_kill_and_a_resume(tmp_path):
    out = tmp_path / "run"
    stage = out / "train"
    p = rlrt(run_args(out, 40), tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline:
        if (stage / "episodes.csv").exists() and len(rows(stage / "episodes.csv")) >= 11:
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert not (stage / "status.json").exists(), "killed before the end"
    # Before the resume the events hold the rows synced before the kill: a prefix of the table.
    before = scalars(stage)["rollout/episode_return"]
    table = expected(rows(stage / "episodes.csv"), EPISODE_TAGS)["rollout/episode_return"]
    assert before == table[: len(before)] and len(before) >= len(table) - 1

    p = rlrt(["run", "--resume", str(out)], tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err.decode()
    assert check(stage) == 40
    assert [f.name for f in stage.glob("events.out.tfevents.*")] == ["events.out.tfevents.000001.rlrt"]
