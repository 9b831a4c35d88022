"""rlrt.vector: batched arrays, the same episodes as single envs, threads, next-step autoreset,
the GIL released while Rust steps."""

import sys
import threading
import time

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import rlrt


def test_spaces_and_batch_layout():
    v = rlrt.vector("CarRacing(actions: Paper20)", 3, threads=2, seed=0)
    assert v.num_envs == 3 and v.threads == 2
    assert v.single_observation_space.shape == (96, 96, 3)
    assert v.observation_space.shape == (3, 96, 96, 3)
    assert v.action_space.shape == (3,)
    assert v.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, infos = v.reset(seed=0)
    assert obs.shape == (3, 96, 96, 3) and obs.dtype == np.uint8 and obs.flags["C_CONTIGUOUS"]
    assert infos["tiles_visited"].dtype == np.int64 and infos["_tiles_visited"].all()
    obs, rew, term, trunc, infos = v.step(np.array([10, 10, 10]))
    assert rew.dtype == np.float64 and rew.shape == (3,)
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_
    assert infos["speed"].dtype == np.float64 and (infos["speed"] > 0).all()
    assert v.observation_space.contains(obs)


@pytest.mark.parametrize("threads", [1, 2, 4])
def test_same_episodes_as_single_envs(threads):
    spec, n, seed = "CarRacing()", 4, 20
    rng = np.random.default_rng(0)
    actions = rng.uniform([-1, 0, 0], [1, 1, 1], size=(30, n, 3)).astype(np.float32)
    v = rlrt.vector(spec, n, threads=threads, seed=0)
    obs, _ = v.reset(seed=seed)
    singles = [rlrt.make(spec, seed=0) for _ in range(n)]
    for i, e in enumerate(singles):
        np.testing.assert_array_equal(obs[i], e.reset(seed=seed + i)[0])
    for a in actions:
        obs, rew, term, trunc, _ = v.step(a)
        for i, e in enumerate(singles):
            o, r, t, tr, _ = e.step(a[i])
            np.testing.assert_array_equal(obs[i], o)
            assert (rew[i], term[i], trunc[i]) == (r, t, tr)


def test_next_step_autoreset():
    n = 3
    v = rlrt.vector("CartPole(max_steps: 5)", n, seed=7)
    v.reset(seed=0)
    for k in range(5):
        obs, rew, term, trunc, _ = v.step(np.zeros(n, dtype=np.int64))
    assert (term | trunc).all() and (rew == 1.0).all()
    # The step after the end resets: the action is ignored, reward 0, flags false, reset obs.
    obs, rew, term, trunc, infos = v.step(np.ones(n, dtype=np.int64))
    assert (rew == 0.0).all() and not term.any() and not trunc.any()
    for i in range(n):
        ref = rlrt.make("CartPole(max_steps: 5)", seed=7 + i)
        ref.reset(seed=i)
        for _ in range(5):
            ref.step(0)
        np.testing.assert_array_equal(obs[i], ref.reset()[0])
    obs, rew, term, trunc, _ = v.step(np.ones(n, dtype=np.int64))
    assert (rew == 1.0).all()


def test_reset_seeds_per_env_and_unseeded():
    v = rlrt.vector("CarRacing()", 2, seed=3)
    a, _ = v.reset(seed=[5, 9])
    b, _ = rlrt.vector("CarRacing()", 2, seed=4).reset(seed=[5, 9])
    np.testing.assert_array_equal(a, b)
    c, _ = rlrt.vector("CarRacing()", 2, seed=3).reset()
    d, _ = rlrt.vector("CarRacing()", 2, seed=3).reset()
    np.testing.assert_array_equal(c, d)


def test_errors():
    v = rlrt.vector("CarRacing(actions: Gymnasium5)", 2)
    v.reset(seed=0)
    with pytest.raises(rlrt.RlrtError, match="1 actions for 2 envs"):
        v.step(np.array([1]))
    with pytest.raises(rlrt.RlrtError, match="out of range: the env has 5 actions"):
        v.step(np.array([1, 5]))
    with pytest.raises(rlrt.RlrtError, match="3 seeds for 2 envs"):
        v.reset(seed=[1, 2, 3])
    with pytest.raises(rlrt.RlrtError, match="at least 1"):
        rlrt.vector("CarRacing()", 0)
    with pytest.raises(rlrt.RlrtError, match="did you mean"):
        rlrt.vector("CartPol()", 2)


def test_the_gil_is_released_while_rust_steps():
    # A Python thread counts while the main thread is inside a call. With a long switch
    # interval it can only count there if the call released the GIL: a C call that keeps the
    # GIL (a sum over a range) lets it count nothing, a vector step lets it count.
    v = rlrt.vector("CarRacing()", 32, threads=1, seed=0)
    v.reset(seed=0)
    actions = np.zeros((32, 3), np.float32)
    ticks, stop = [0], [False]

    def tick():
        while not stop[0]:
            ticks[0] += 1
            if ticks[0] % 100 == 0:
                time.sleep(0)  # hands the GIL back at once when the main thread wants it

    old = sys.getswitchinterval()
    sys.setswitchinterval(1.0)
    t = threading.Thread(target=tick, daemon=True)
    t.start()
    try:
        during_step, during_sum = [], []
        for _ in range(3):
            before = ticks[0]
            v.step(actions)
            during_step.append(ticks[0] - before)
            before = ticks[0]
            sum(range(300_000))
            during_sum.append(ticks[0] - before)
    finally:
        stop[0] = True
        t.join()
        sys.setswitchinterval(old)
    assert max(during_sum) == 0, during_sum
    assert min(during_step) > 0, during_step
