"""One rlrt env as a ``gymnasium.Env``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _rlrt
from ._plugins import build_seed, package_dirs
from ._spaces import to_gymnasium


class RlrtEnv(gym.Env):
    """An rlrt env, built from a RON component string as ``rlrt play`` takes it
    (``"CarRacing(actions: Paper20, variant: NoTermination)"``) or a scenario file (its ``env``).

    ``seed`` is the build seed (the env's own random stream, used by ``reset()`` without a
    seed); ``None`` draws it from entropy. ``wrappers`` is a RON list of rlrt wrappers applied in
    Rust, innermost first (``"[ActionRepeat(3), Grayscale()]"``). Truncation
    (``max_episode_steps``, ``max_steps``) is the env's own, so no ``TimeLimit`` is needed.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        env: str,
        render_mode: str | None = None,
        seed: int | None = None,
        wrappers: str | None = None,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: rlrt envs render 'rgb_array' (or None)")
        self._env = _rlrt.Env(env, build_seed(seed), wrappers, package_dirs())
        self.env_string: str = self._env.resolved
        self.observation_space = to_gymnasium(self._env.observation_space())
        self.action_space = to_gymnasium(self._env.action_space())
        self._discrete = isinstance(self.action_space, spaces.Discrete)
        self.render_mode = render_mode

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options:
            raise _rlrt.RlrtError(f"reset options {sorted(options)}: rlrt envs take none")
        return self._env.reset(seed)

    def step(self, action):
        if self._discrete:
            if isinstance(action, np.ndarray) and action.size == 1:
                action = action.reshape(()).item() if action.dtype.kind in "iu" else action
        else:
            action = np.ascontiguousarray(action, dtype=np.float32)
        return self._env.step(action)

    def render(self, mode: str | None = None):
        """The current frame as an RGB array (``rgb_array``; ``mode`` is accepted for older code
        that passes it). ``None`` when the env was made without a ``render_mode``."""
        mode = mode or self.render_mode
        if mode is None:
            return None
        if mode != "rgb_array":
            raise ValueError(f"render mode {mode!r}: rlrt envs render 'rgb_array'")
        frame = self._env.render()
        if frame is None:
            raise _rlrt.RlrtError(f"{self.env_string} draws no frames")
        return frame

    def __repr__(self) -> str:
        return f"RlrtEnv({self.env_string})"
