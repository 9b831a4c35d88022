"""rlrt's CarRacing against Gymnasium's CarRacing-v3 through the Python API.

For seeds 0-9 and one fixed action sequence (gas, a gentle weave, braking: 100 steps), both envs
must visit the same tiles and give returns within 1e-3, and every observation must be within the
tolerance book/src/python.md states (from the CarRacing chapter's renderer measurements): a mean
absolute difference of at most 0.6 grey levels per channel, and at least 96.5 % of values within
3 levels.
"""

import gymnasium as gym
import numpy as np
import pytest

import rlrt

MEAN_ABS_DIFF = 0.6
WITHIN_3_LEVELS = 0.965


def actions():
    out = []
    for t in range(100):
        if t < 40:
            out.append([0.0, 0.5, 0.0])
        elif t < 70:
            out.append([0.3 * np.sin(t / 5), 0.2, 0.0])
        else:
            out.append([0.0, 0.0, 0.3])
    return np.array(out, dtype=np.float32)


def frame_diff(a, b):
    d = np.abs(a.astype(np.int16) - b.astype(np.int16))
    return d.mean(), (d <= 3).mean()


@pytest.mark.parametrize("seed", range(10))
def test_matches_gymnasium(seed):
    ours = rlrt.make("CarRacing(actions: Continuous)")
    theirs = gym.make("CarRacing-v3")
    assert ours.action_space == theirs.action_space
    o_ours, info = ours.reset(seed=seed)
    o_theirs, _ = theirs.reset(seed=seed)
    assert info["tiles_total"] == len(theirs.unwrapped.track)
    frames = [frame_diff(o_ours, o_theirs)]
    ret_ours = ret_theirs = 0.0
    for a in actions():
        o_ours, r_ours, t_ours, tr_ours, info = ours.step(a)
        o_theirs, r_theirs, t_theirs, tr_theirs, _ = theirs.step(a)
        ret_ours += r_ours
        ret_theirs += r_theirs
        assert (t_ours, tr_ours) == (t_theirs, tr_theirs)
        frames.append(frame_diff(o_ours, o_theirs))
    assert info["tiles_visited"] == theirs.unwrapped.tile_visited_count
    assert info["tiles_visited"] > 10, "the sequence should drive over many tiles"
    assert abs(ret_ours - ret_theirs) < 1e-3, (ret_ours, ret_theirs)
    worst_mean = max(m for m, _ in frames)
    worst_within = min(w for _, w in frames)
    assert worst_mean <= MEAN_ABS_DIFF, worst_mean
    assert worst_within >= WITHIN_3_LEVELS, worst_within
