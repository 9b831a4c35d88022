"""Stable-Baselines3 on rlrt envs: its own env checker, and DQN training end to end."""

import numpy as np
from stable_baselines3 import DQN
from stable_baselines3.common.env_checker import check_env

import rlrt


def test_sb3_check_env():
    check_env(rlrt.make("CarRacing(actions: Paper20, variant: NoTermination)"))
    check_env(rlrt.make("CartPole()"))


def test_dqn_trains_on_cartpole():
    env = rlrt.make("CartPole()", seed=0)
    model = DQN("MlpPolicy", env, learning_starts=500, train_freq=4, buffer_size=5000,
                exploration_fraction=0.5, seed=0, device="cpu")
    before = [p.detach().clone() for p in model.q_net.parameters()]
    model.learn(total_timesteps=3000)
    assert model.num_timesteps == 3000
    assert model._n_updates >= (3000 - 500) // 4 - 1
    assert len(model.ep_info_buffer) > 10, "episodes ended through the env's own termination"
    after = list(model.q_net.parameters())
    assert any(not np.allclose(b.numpy(), a.detach().numpy()) for b, a in zip(before, after))
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(int(action))


def test_dqn_trains_on_carracing_pixels():
    # The paper's view of CarRacing, built in Rust: action repeat 3, grey 48x48 frames, 4 stacked.
    env = rlrt.make(
        "CarRacing(actions: Paper20, variant: NoTermination, max_episode_steps: 600)",
        wrappers="[ActionRepeat(3), Grayscale(), Resize(48, 48), FrameStack(4)]",
        seed=0,
    )
    assert env.observation_space.shape == (4, 48, 48)
    model = DQN("CnnPolicy", env, learning_starts=1000, train_freq=8, buffer_size=1500,
                batch_size=32, seed=0, device="cpu")
    model.learn(total_timesteps=1500)
    assert model.num_timesteps >= 1500
    assert model._n_updates >= (1500 - 1000) // 8 - 1
    assert len(model.ep_info_buffer) >= 5, "200-action episodes ended by truncation"
