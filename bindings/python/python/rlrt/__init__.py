"""rlrt's environments as Gymnasium environments.

``rlrt.make("CarRacing(actions: Paper20, variant: NoTermination)")`` builds any env an rlrt plugin
registers, from the same RON component strings as ``rlrt play``, as a ``gymnasium.Env``;
``rlrt.vector(env, n, threads=...)`` steps n of them on Rust threads as a
``gymnasium.vector.VectorEnv``. Plugins are found on ``RLRT_PLUGIN_PATH`` first, then among the
package's own copies of the default plugins. Importing ``rlrt`` registers ``rlrt/CarRacing-v3``
and ``rlrt/CartPole-v1`` with Gymnasium.
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.vector import AutoresetMode

from . import _rlrt
from ._plugins import package_dirs
from ._rlrt import RlrtError
from .env import RlrtEnv
from .vector import RlrtVectorEnv

__version__ = _rlrt.__version__
__all__ = ["make", "vector", "plugins", "RlrtEnv", "RlrtVectorEnv", "RlrtError"]


def make(
    env: str,
    render_mode: str | None = None,
    seed: int | None = None,
    wrappers: str | None = None,
) -> RlrtEnv:
    """The rlrt env ``env`` (a component string or a scenario file) as a ``gymnasium.Env``;
    see :class:`RlrtEnv`."""
    return RlrtEnv(env, render_mode=render_mode, seed=seed, wrappers=wrappers)


def vector(
    env: str,
    n: int,
    threads: int | None = None,
    seed: int | None = None,
    wrappers: str | None = None,
    autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
) -> RlrtVectorEnv:
    """``n`` copies of ``env`` stepped on ``threads`` Rust threads as a
    ``gymnasium.vector.VectorEnv``, autoresetting in ``autoreset_mode`` (``NEXT_STEP`` or
    ``SAME_STEP``); see :class:`RlrtVectorEnv`."""
    return RlrtVectorEnv(
        env, n, threads=threads, seed=seed, wrappers=wrappers, autoreset_mode=autoreset_mode
    )


def plugins() -> list[tuple[str, str, str]]:
    """Every env component on the search path as ``(name, plugin, about)``."""
    return _rlrt.plugins(package_dirs())


#: Gymnasium ids registered on import, with the component string each makes.
REGISTERED = {
    "rlrt/CarRacing-v3": "CarRacing()",
    "rlrt/CartPole-v1": "CartPole()",
}
for _id, _env in REGISTERED.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point="rlrt:make", kwargs={"env": _env})
