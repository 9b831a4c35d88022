"""rlrt spaces (as the extension module describes them) as Gymnasium spaces."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces


def to_gymnasium(desc: dict) -> spaces.Space:
    """``{"kind": "discrete", "n": n}`` becomes ``Discrete(n)``; a ``"box"`` becomes a ``Box`` of
    uint8 (pixels, bounds 0..255) or float32 with the given shape and bounds (a scalar for every
    element, or a list with one per element)."""
    if desc["kind"] == "discrete":
        return spaces.Discrete(desc["n"])
    shape = tuple(desc["shape"])
    if desc["dtype"] == "uint8":
        return spaces.Box(int(desc["low"]), int(desc["high"]), shape, np.uint8)

    def bound(value):
        a = np.asarray(value, dtype=np.float32)
        return a.reshape(shape) if a.ndim else np.float32(a)

    return spaces.Box(bound(desc["low"]), bound(desc["high"]), shape, np.float32)
