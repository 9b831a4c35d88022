"""Benchmarks of the rlrt Python package against Gymnasium, measured in the same run.

    python bindings/python/bench.py [--seconds S] [--sb3-steps N] [--torch-threads T]
                                    [--skip-stepping] [--skip-sb3]

Prints one JSON line per result, in `rlrt bench`'s format: {"bench": "python", "metric", "value",
"unit", "reference", "ratio", "note"}, where `reference` is the same quantity for Gymnasium and
ratio = value / reference. The note names the CPU, the core count and the load average.

- make_steps_per_s: rlrt.make("CarRacing()") against gymnasium.make("CarRacing-v3"), one
  thread, the same pre-drawn random continuous actions, resetting when an episode ends;
- make_cartpole_steps_per_s: the same for CartPole() and CartPole-v1 (alternating actions);
- vector_n{n}_vs_{sync,async}_steps_per_s (n = 1, 2, 8): env steps per second of
  rlrt.vector("CarRacing()", n) (one Rust thread per core, at most n) against Gymnasium's
  SyncVectorEnv and AsyncVectorEnv of n CarRacing-v3;
- sb3_dqn_{carracing,cartpole}_steps_per_s: Stable-Baselines3 DQN `learn` end to end, timesteps
  per second, on rlrt's env against Gymnasium's (CarRacing with the 5 discrete actions and
  CnnPolicy; CartPole-v1 with MlpPolicy), torch on --torch-threads threads (default 1).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import gymnasium as gym
import numpy as np

import rlrt


def cpu_note() -> str:
    model = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{model}, {os.cpu_count()} cores, load average {load:.1f}"


def record(metric: str, value: float, reference: float | None, note: str) -> None:
    line = {
        "bench": "python",
        "metric": metric,
        "value": round(value, 3),
        "unit": "steps/s",
        "reference": None if reference is None else round(reference, 3),
        "ratio": None if not reference else round(value / reference, 3),
        "note": f"{note}; {cpu_note()}",
    }
    print(json.dumps(line), flush=True)


def random_actions(n: int, shape=()) -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.uniform([-1, 0, 0], [1, 1, 1], size=(n, *shape, 3)).astype(np.float32)


def single_rate(env, seconds: float, action=None) -> float:
    actions = random_actions(4096)
    action = action or (lambda k: actions[k % len(actions)])
    env.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        _, _, term, trunc, _ = env.step(action(steps))
        steps += 1
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector_rate(envs, n: int, seconds: float) -> float:
    actions = random_actions(1024, (n,))
    envs.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        envs.step(actions[steps % len(actions)])
        steps += 1
    return steps * n / (time.perf_counter() - start)


def sb3_rate(env, policy: str, steps: int) -> float:
    from stable_baselines3 import DQN

    model = DQN(policy, env, learning_starts=steps // 3, buffer_size=steps, train_freq=4,
                seed=0, device="cpu")
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    return steps / (time.perf_counter() - start)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=5.0, help="time per stepping measurement")
    p.add_argument("--sb3-steps", type=int, default=3000, help="DQN timesteps per SB3 measurement")
    p.add_argument("--torch-threads", type=int, default=1, help="torch threads for SB3")
    p.add_argument("--skip-stepping", action="store_true", help="leave out the stepping measurements")
    p.add_argument("--skip-sb3", action="store_true", help="leave out the SB3 DQN measurements")
    args = p.parse_args()
    s = args.seconds
    if not args.skip_stepping:
        stepping(s)
    if not args.skip_sb3:
        import torch

        torch.set_num_threads(args.torch_threads)
        sb3(args.sb3_steps)


def stepping(s: float) -> None:
    """The single-env and vector stepping measurements."""
    ours = single_rate(rlrt.make("CarRacing()", seed=0), s)
    theirs = single_rate(gym.make("CarRacing-v3"), s)
    record("make_steps_per_s", ours, theirs, "CarRacing, random continuous actions, 1 thread; reference gymnasium.make('CarRacing-v3')")
    ours = single_rate(rlrt.make("CartPole()", seed=0), s, lambda k: k % 2)
    theirs = single_rate(gym.make("CartPole-v1"), s, lambda k: k % 2)
    record("make_cartpole_steps_per_s", ours, theirs, "CartPole, alternating actions, 1 thread; reference gymnasium.make('CartPole-v1')")

    for n in (1, 2, 8):
        v = rlrt.vector("CarRacing()", n, seed=0)
        ours = vector_rate(v, n, s)
        sync = gym.vector.SyncVectorEnv([lambda: gym.make("CarRacing-v3")] * n)
        theirs_sync = vector_rate(sync, n, s)
        sync.close()
        asyn = gym.vector.AsyncVectorEnv([lambda: gym.make("CarRacing-v3")] * n)
        theirs_async = vector_rate(asyn, n, s)
        asyn.close()
        note = f"rlrt.vector n={n}, {v.threads} Rust threads; env steps/s"
        record(f"vector_n{n}_vs_sync_steps_per_s", ours, theirs_sync, note + "; reference SyncVectorEnv")
        record(f"vector_n{n}_vs_async_steps_per_s", ours, theirs_async, note + "; reference AsyncVectorEnv")


def sb3(k: int) -> None:
    """SB3 DQN end to end on each env."""
    import torch

    threads = f"torch threads {torch.get_num_threads()}"
    ours = sb3_rate(rlrt.make("CarRacing(actions: Gymnasium5)", seed=0), "CnnPolicy", k)
    theirs = sb3_rate(gym.make("CarRacing-v3", continuous=False), "CnnPolicy", k)
    record("sb3_dqn_carracing_steps_per_s", ours, theirs, f"SB3 DQN CnnPolicy learn({k}), {threads}; reference CarRacing-v3(continuous=False)")
    ours = sb3_rate(rlrt.make("CartPole()", seed=0), "MlpPolicy", k)
    theirs = sb3_rate(gym.make("CartPole-v1"), "MlpPolicy", k)
    record("sb3_dqn_cartpole_steps_per_s", ours, theirs, f"SB3 DQN MlpPolicy learn({k}), {threads}; reference CartPole-v1")


if __name__ == "__main__":
    main()
