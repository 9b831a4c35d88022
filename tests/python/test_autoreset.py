"""rlrt.vector's two autoreset modes against Gymnasium's own SyncVectorEnv over rlrt.make envs:
the same seeds and actions give the same observations, rewards, flags and infos (final_obs and
final_info included), compared with Gymnasium's data_equivalence and check_environments_match."""

import functools

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.utils.env_match import check_environments_match
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers.vector import RecordEpisodeStatistics

import rlrt

MODES = [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP]
# Episodes that end often and at different steps in different envs: CartPole terminates under
# random actions, and the short limits truncate.
SPECS = [
    "CartPole()",
    "CartPole(max_steps: 9)",
    "CarRacing(actions: Gymnasium5, max_episode_steps: Some(7))",
]


def sync_reference(spec, n, seed, mode):
    """Gymnasium's SyncVectorEnv over n rlrt.make envs built as rlrt.vector builds them."""
    return SyncVectorEnv(
        [functools.partial(rlrt.make, spec, seed=seed + i) for i in range(n)],
        autoreset_mode=mode,
    )


def assert_same(a, b, what):
    assert data_equivalence(a, b, exact=True), f"{what}:\nrlrt.vector: {a}\nSyncVectorEnv: {b}"


@pytest.mark.parametrize("threads", [1, 3])
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("spec", SPECS)
def test_matches_sync_vector_env(spec, mode, threads):
    n, seed, steps = 4, 5, 40
    v = rlrt.vector(spec, n, threads=threads, seed=seed, autoreset_mode=mode)
    ref = sync_reference(spec, n, seed, mode)
    assert v.metadata["autoreset_mode"] == ref.metadata["autoreset_mode"] == mode
    assert v.action_space == ref.action_space
    assert v.observation_space == ref.observation_space
    for what, a, b in zip(["obs", "infos"], v.reset(seed=11), ref.reset(seed=11)):
        assert_same(a, b, f"reset {what}")
    v.action_space.seed(3)
    ended = 0
    for t in range(steps):
        actions = v.action_space.sample()
        got, want = v.step(actions), ref.step(actions)
        for what, a, b in zip(["obs", "rewards", "terminated", "truncated", "infos"], got, want):
            assert_same(a, b, f"step {t} {what}")
        ended += int((got[2] | got[3]).sum())
    assert ended >= n, f"only {ended} episodes ended in {steps} steps: the test tests little"


def test_same_step_layout():
    n = 3
    v = rlrt.vector("CartPole(max_steps: 4)", n, seed=7, autoreset_mode=AutoresetMode.SAME_STEP)
    assert v.autoreset_mode == AutoresetMode.SAME_STEP
    obs, _ = v.reset(seed=0)
    for _ in range(3):
        obs, rew, term, trunc, infos = v.step(np.zeros(n, dtype=np.int64))
        assert "final_obs" not in infos and "_final_obs" not in infos
    # The 4th step ends every episode and resets within the step: its reward and flags stand, the
    # returned observation is the reset's, the episode's last one is in infos["final_obs"].
    obs, rew, term, trunc, infos = v.step(np.zeros(n, dtype=np.int64))
    assert (rew == 1.0).all() and (term | trunc).all()
    assert infos["_final_obs"].all() and infos["_final_info"].all()
    assert infos["final_obs"].dtype == object and infos["final_obs"].shape == (n,)
    for i in range(n):
        ref = rlrt.make("CartPole(max_steps: 4)", seed=7 + i)
        ref.reset(seed=i)
        for _ in range(4):
            last = ref.step(0)[0]
        np.testing.assert_array_equal(infos["final_obs"][i], last)
        np.testing.assert_array_equal(obs[i], ref.reset()[0])
    # The next step is an ordinary step, not a reset.
    _, rew, _, _, infos = v.step(np.ones(n, dtype=np.int64))
    assert (rew == 1.0).all() and "final_obs" not in infos


def test_same_step_with_gymnasium_checker():
    # Gymnasium's check_environments_match steps both with the same sampled actions and compares
    # every return; with one env its flags are plain enough for its `==` checks.
    spec = "CartPole(max_steps: 6)"
    mode = AutoresetMode.SAME_STEP
    check_environments_match(
        rlrt.vector(spec, 1, seed=2, autoreset_mode=mode),
        sync_reference(spec, 1, 2, mode),
        num_steps=30,
        seed=4,
    )


@pytest.mark.parametrize("mode", MODES)
def test_episode_statistics_wrapper(mode):
    # Gymnasium's vector wrappers read metadata["autoreset_mode"]: its episode statistics over
    # rlrt.vector are those over SyncVectorEnv.
    spec, n = "CartPole()", 3
    v = RecordEpisodeStatistics(rlrt.vector(spec, n, seed=1, autoreset_mode=mode))
    ref = RecordEpisodeStatistics(sync_reference(spec, n, 1, mode))
    v.reset(seed=0)
    ref.reset(seed=0)
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(80):
        a = rng.integers(0, 2, size=n)
        info_v, info_ref = v.step(a)[4], ref.step(a)[4]
        assert ("episode" in info_v) == ("episode" in info_ref)
        if "episode" in info_v:
            # Returns, lengths and the masks; "t" is wall-clock time.
            for key in ["r", "l"]:
                assert_same(info_v["episode"][key], info_ref["episode"][key], f"episode {key}")
            assert_same(info_v["_episode"], info_ref["_episode"], "_episode")
            episodes += int(info_v["_episode"].sum())
    assert episodes >= n
    assert len(v.return_queue) == len(ref.return_queue) == episodes
    assert list(v.return_queue) == list(ref.return_queue)
    assert list(v.length_queue) == list(ref.length_queue)


def test_autoreset_mode_errors():
    with pytest.raises(rlrt.RlrtError, match="NEXT_STEP and AutoresetMode.SAME_STEP"):
        rlrt.vector("CartPole()", 2, autoreset_mode=AutoresetMode.DISABLED)
    with pytest.raises(rlrt.RlrtError, match="autoreset_mode='next'"):
        rlrt.vector("CartPole()", 2, autoreset_mode="next")
    # Gymnasium's string values name the modes too.
    v = rlrt.vector("CartPole()", 2, autoreset_mode="SameStep")
    assert v.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    # The class default is unchanged by an instance's mode.
    assert rlrt.RlrtVectorEnv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert rlrt.vector("CartPole()", 2).metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
