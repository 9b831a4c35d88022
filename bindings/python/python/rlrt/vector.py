"""n rlrt envs stepped on Rust threads as a ``gymnasium.vector.VectorEnv``."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _rlrt
from ._plugins import build_seed, package_dirs
from ._spaces import to_gymnasium


class RlrtVectorEnv(VectorEnv):
    """``num_envs`` copies of one rlrt env, stepped together on ``threads`` Rust threads
    (``None``: one per core, at most ``num_envs``) with the GIL released. Observations of all envs
    arrive in one array ``(num_envs, *obs_shape)`` that each env's thread wrote its row of.

    ``autoreset_mode`` is one of Gymnasium 1.x's (``metadata["autoreset_mode"]`` says which):

    - ``AutoresetMode.NEXT_STEP`` (the default): the step after an env's episode ended resets it
      (its action is ignored, reward 0, both flags false);
    - ``AutoresetMode.SAME_STEP``: the step that ends an episode resets the env; it returns that
      step's reward and flags with the reset's observation and infos, and the episode's last
      observation and info in ``infos["final_obs"]`` and ``infos["final_info"]`` (masks
      ``_final_obs`` and ``_final_info``), as Gymnasium's ``SyncVectorEnv`` does.

    ``AutoresetMode.DISABLED`` is not offered (it needs partial resets). Env i is built with seed
    ``seed + i``; ``reset(seed=s)`` resets env i with ``s + i`` (or with ``s[i]`` for a list).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        env: str,
        num_envs: int,
        threads: int | None = None,
        seed: int | None = None,
        wrappers: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
    ):
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise _rlrt.RlrtError(
                f"autoreset_mode={autoreset_mode!r}: rlrt.vector has AutoresetMode.NEXT_STEP "
                "and AutoresetMode.SAME_STEP"
            )
        self._vec = _rlrt.VecEnv(
            env,
            num_envs,
            threads or 0,
            build_seed(seed),
            wrappers,
            package_dirs(),
            mode.value,
        )
        self.autoreset_mode: AutoresetMode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.env_string: str = self._vec.resolved
        self.threads: int = self._vec.threads
        self.num_envs = num_envs
        self.single_observation_space = to_gymnasium(self._vec.observation_space())
        self.single_action_space = to_gymnasium(self._vec.action_space())
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._discrete = isinstance(self.single_action_space, spaces.Discrete)

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ):
        if options:
            raise _rlrt.RlrtError(f"reset options {sorted(options)}: rlrt envs take none")
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            super().reset(seed=int(seed))
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = [None if s is None else int(s) for s in seed]
        obs, _, _, _, infos = self._vec.reset(seeds)
        return obs, infos

    def step(self, actions):
        if self._discrete:
            actions = np.ascontiguousarray(actions, dtype=np.int64).reshape(-1)
        else:
            actions = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        return self._vec.step(actions)

    def __repr__(self) -> str:
        return f"RlrtVectorEnv({self.env_string}, num_envs={self.num_envs}, threads={self.threads})"
