"""rlrt.make: Gymnasium's own checker, determinism, spaces, rendering and errors."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rlrt

ACTIONS = ["Continuous", "Gymnasium5", "Paper20"]
VARIANTS = ["Gymnasium", "Paper", "NoTermination"]


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("actions", ACTIONS)
def test_check_env_carracing(actions, variant):
    env = rlrt.make(f"CarRacing(actions: {actions}, variant: {variant})", render_mode="rgb_array")
    check_env(env, skip_render_check=False)
    assert env.observation_space == gym.spaces.Box(0, 255, (96, 96, 3), np.uint8)
    n = {"Continuous": None, "Gymnasium5": 5, "Paper20": 20}[actions]
    if n is None:
        steer_gas_brake = gym.spaces.Box(
            np.array([-1, 0, 0], np.float32), np.array([1, 1, 1], np.float32), dtype=np.float32
        )
        assert env.action_space == steer_gas_brake
    else:
        assert env.action_space == gym.spaces.Discrete(n)


def test_check_env_cartpole():
    env = rlrt.make("CartPole()")
    check_env(env)
    assert env.observation_space.shape == (4,) and env.observation_space.dtype == np.float32
    assert env.action_space == gym.spaces.Discrete(2)


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    frames, rewards = [obs], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        frames.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.stack(frames), np.array(rewards)


def test_same_seed_same_episode_whatever_the_build_seed():
    actions = [10] * 40 + [3] * 40 + [17] * 40
    a = rollout(rlrt.make("CarRacing(actions: Paper20)", seed=1), 7, actions)
    b = rollout(rlrt.make("CarRacing(actions: Paper20)", seed=2), 7, actions)
    c = rollout(rlrt.make("CarRacing(actions: Paper20)", seed=1), 8, actions)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0][0], c[0][0]), "seeds 7 and 8 drew the same track"


def test_unseeded_reset_follows_the_build_seed():
    first = [rlrt.make("CarRacing()", seed=s).reset()[0] for s in (5, 5, 6)]
    np.testing.assert_array_equal(first[0], first[1])
    assert not np.array_equal(first[0], first[2])


def test_observations_are_numpy_arrays_of_the_space():
    env = rlrt.make("CarRacing(actions: Gymnasium5)")
    obs, info = env.reset(seed=0)
    assert isinstance(obs, np.ndarray) and obs.dtype == np.uint8 and obs.shape == (96, 96, 3)
    assert obs.flags["C_CONTIGUOUS"] and obs.flags["WRITEABLE"]
    assert info["tiles_visited"] == 2 and info["tiles_total"] > 200
    obs, reward, terminated, truncated, info = env.step(np.int64(3))
    assert isinstance(reward, float) and terminated is False and truncated is False
    assert info["steps"] == 1
    cart = rlrt.make("CartPole()")
    obs, _ = cart.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (4,)


def test_render_rgb_array():
    env = rlrt.make("CarRacing()", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 600, 3) and frame.dtype == np.uint8
    assert frame.std() > 10, "the frame is blank"
    np.testing.assert_array_equal(env.render(mode="rgb_array"), frame)
    assert rlrt.make("CarRacing()").render() is None
    with pytest.raises(ValueError, match="rgb_array"):
        rlrt.make("CarRacing()", render_mode="human")
    cart = rlrt.make("CartPole()", render_mode="rgb_array")
    cart.reset(seed=0)
    with pytest.raises(rlrt.RlrtError, match="draws no frames"):
        cart.render()


def test_truncation_is_the_envs_own():
    env = rlrt.make("CartPole(max_steps: 5)")
    env.reset(seed=0)
    flags = [env.step(i % 2)[2:4] for i in range(5)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])


def test_wrappers_apply_in_rust():
    env = rlrt.make("CarRacing(actions: Paper20)", wrappers="[ActionRepeat(3), Grayscale(), Resize(64, 64), FrameStack(4)]")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 64, 64) and env.observation_space.shape == (4, 64, 64)
    _, _, _, _, info = env.step(10)
    assert info["frames"] == 3


def test_gymnasium_make_registered_ids():
    env = gym.make("rlrt/CarRacing-v3")
    obs, _ = env.reset(seed=0)
    ours = rlrt.make("CarRacing()").reset(seed=0)[0]
    np.testing.assert_array_equal(obs, ours)
    env = gym.make("rlrt/CarRacing-v3", env="CarRacing(actions: Gymnasium5)")
    assert env.action_space == gym.spaces.Discrete(5)
    env = gym.make("rlrt:rlrt/CartPole-v1")
    assert env.action_space == gym.spaces.Discrete(2)


def test_scenario_file_as_env(tmp_path):
    scenario = tmp_path / "s.ron"
    scenario.write_text(
        '(plugins: ["cartpole", "random"], seed: 0, env: CartPole(max_steps: 7), '
        'stages: [Train(name: "t", agent: Random(), budget: Episodes(1))])\n'
    )
    env = rlrt.make(str(scenario))
    assert env.env_string == "CartPole(max_steps: 7)"
    missing = tmp_path / "missing.ron"
    with pytest.raises(rlrt.RlrtError, match="missing.ron"):
        rlrt.make(str(missing))


def test_bad_component_string_is_an_rlrt_error():
    with pytest.raises(rlrt.RlrtError, match="did you mean `CarRacing`"):
        rlrt.make("CarRacin()")
    with pytest.raises(rlrt.RlrtError, match="supersample must be in 1..=8"):
        rlrt.make("CarRacing(supersample: 0)")
    with pytest.raises(rlrt.RlrtError, match="Unexpected field named `action`.*did you mean `actions`"):
        rlrt.make("CarRacing(action: Paper20)")
    with pytest.raises(rlrt.RlrtError, match="Grayscal"):
        rlrt.make("CarRacing()", wrappers="[Grayscal()]")
    assert issubclass(rlrt.RlrtError, ValueError)


def test_bad_action_is_an_rlrt_error():
    env = rlrt.make("CarRacing(actions: Paper20)")
    env.reset(seed=0)
    with pytest.raises(rlrt.RlrtError, match="out of range: the env has 20 actions"):
        env.step(20)
    with pytest.raises(rlrt.RlrtError, match="out of range"):
        env.step(-1)
    with pytest.raises(rlrt.RlrtError, match="not an integer"):
        env.step("left")
    cont = rlrt.make("CarRacing()")
    cont.reset(seed=0)
    with pytest.raises(rlrt.RlrtError, match=r"shape \[2\]: the env takes shape \[3\]"):
        cont.step([0.0, 1.0])
    with pytest.raises(rlrt.RlrtError, match="must be finite"):
        cont.step([0.0, float("nan"), 0.0])
    # The env is still usable after refused actions.
    assert cont.step([0.0, 1.0, 0.0])[0].shape == (96, 96, 3)
    with pytest.raises(rlrt.RlrtError, match="take none"):
        cont.reset(options={"zoom": 2})


def test_plugins_lists_the_default_envs():
    names = {name for name, _, _ in rlrt.plugins()}
    assert {"CarRacing", "CartPole"} <= names
