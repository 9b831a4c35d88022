"""The Python half of rlrt's Gymnasium plugin.

`make` builds the env, `describe` turns a space into plain values, and a `Bridge` does each
reset, step and render in one call, returning bytes and plain Python values that the Rust half
copies out.
"""

import importlib
import json
import math

import gymnasium
import numpy as np


class UnknownId(LookupError):
    """The id names no registered Gymnasium env."""


def find_spec(env_id):
    """The registered spec of `env_id`; `module:Env-v0` imports `module` first."""
    module, name = (None, env_id) if ":" not in env_id else env_id.split(":", 1)
    if module is not None:
        importlib.import_module(module)
    try:
        return gymnasium.spec(name)
    except gymnasium.error.Error as e:
        raise UnknownId(str(e)) from None


def make(env_id, kwargs_json):
    """`gymnasium.make(env_id, **kwargs)`, with `render_mode="rgb_array"` added when the env
    supports it and the kwargs do not choose a render mode."""
    kwargs = json.loads(kwargs_json)
    spec = find_spec(env_id)
    if "render_mode" not in kwargs and "render_mode" not in (spec.kwargs or {}):
        creator = spec.entry_point
        if isinstance(creator, str):
            creator = gymnasium.envs.registration.load_env_creator(creator)
        metadata = getattr(creator, "metadata", None)
        if isinstance(metadata, dict) and "rgb_array" in (metadata.get("render_modes") or ()):
            kwargs["render_mode"] = "rgb_array"
    return gymnasium.make(env_id, **kwargs)


def describe(space, role):
    """(kind, dtype, shape, low, high, n, start, text) of an observation or action space.

    kind is "discrete", "box" or "other"; low and high are per element, row-major, as floats.
    MultiBinary and MultiDiscrete observations are described as integer boxes."""
    s = gymnasium.spaces
    text = repr(space)
    if isinstance(space, s.Discrete):
        return ("discrete", "int64", [], [], [], int(space.n), int(space.start), text)
    if isinstance(space, s.Box):
        low = np.broadcast_to(space.low, space.shape).astype(np.float64).ravel().tolist()
        high = np.broadcast_to(space.high, space.shape).astype(np.float64).ravel().tolist()
        return ("box", str(space.dtype), list(space.shape), low, high, 0, 0, text)
    if role == "observation" and isinstance(space, s.MultiBinary):
        n = int(np.prod(space.shape))
        return ("box", "int8", list(space.shape), [0.0] * n, [1.0] * n, 0, 0, text)
    if role == "observation" and isinstance(space, s.MultiDiscrete):
        start = np.broadcast_to(space.start, space.shape).astype(np.float64)
        high = start + np.asarray(space.nvec, dtype=np.float64) - 1
        return ("box", "int64", list(space.shape), start.ravel().tolist(), high.ravel().tolist(), 0, 0, text)
    return ("other", "", [], [], [], 0, 0, text)


def _info(info):
    """The JSON text of `info`'s scalar entries (numbers, booleans, strings); "" when none."""
    if not info:
        return ""
    out = {}
    for k, v in info.items():
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            continue
        if isinstance(v, (bool, int, float, str)):
            out[str(k)] = v
    return json.dumps(out) if out else ""


class Bridge:
    """One env, with the conversions the Rust half chose for its spaces.

    obs_kind: "u8" or "f32" (a box, converted to that dtype) or "onehot" (a discrete space, as a
    one-hot float vector of `obs_n`). act_kind: "discrete" (index + `act_start`) or "box" (a
    vector reshaped to `act_shape` as `act_dtype`)."""

    def __init__(self, env, obs_kind, obs_n, obs_start, act_kind, act_dtype, act_shape, act_start):
        self.env = env
        self.obs_kind = obs_kind
        self.obs_dtype = np.uint8 if obs_kind == "u8" else np.float32
        self.obs_n = obs_n
        self.obs_start = obs_start
        self.act_kind = act_kind
        self.act_dtype = np.dtype(act_dtype) if act_dtype else None
        self.act_shape = tuple(act_shape)
        self.act_start = act_start

    def _obs(self, x):
        if self.obs_kind == "onehot":
            v = np.zeros(self.obs_n, np.float32)
            v[int(x) - self.obs_start] = 1.0
            return v.tobytes()
        return np.ascontiguousarray(x, dtype=self.obs_dtype).tobytes()

    def reset(self, seed):
        """`env.reset(seed=seed)` as (observation bytes, info JSON)."""
        x, info = self.env.reset(seed=seed)
        return self._obs(x), _info(info)

    def step(self, action):
        """`env.step(action)` as (observation bytes, reward, terminated, truncated, info JSON)."""
        if self.act_kind == "discrete":
            a = int(action) + self.act_start
        else:
            a = np.asarray(action, dtype=self.act_dtype).reshape(self.act_shape)
        x, reward, terminated, truncated, info = self.env.step(a)
        return self._obs(x), float(reward), bool(terminated), bool(truncated), _info(info)

    def render(self):
        """The `rgb_array` frame as (shape, bytes), or None when the env draws none."""
        if getattr(self.env, "render_mode", None) != "rgb_array":
            return None
        frame = self.env.render()
        if frame is None:
            return None
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if frame.ndim != 3 or frame.shape[2] != 3:
            return None
        return list(frame.shape), frame.tobytes()

    def close(self):
        """`env.close()`."""
        self.env.close()


def python_steps_per_s(env_id, kwargs_json, actions, seconds):
    """Steps/s of the env stepped by a plain Python loop (Gymnasium called from Python): the
    reference of `rlrt bench gymnasium`. Same env, actions and resets as the Rust loop."""
    import time

    env = make(env_id, kwargs_json)
    env.reset(seed=0)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            n += 1
            if terminated or truncated:
                env.reset()
    rate = n / (time.perf_counter() - t0)
    env.close()
    return rate
