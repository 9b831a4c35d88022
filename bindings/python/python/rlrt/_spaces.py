"""rlrt spaces (as the extension module describes them) as Gymnasium spaces."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces


def to_gymnasium(desc: dict) -> spaces.Space:
    """``{"kind": "discrete", "n": n}`` becomes ``Discrete(n)``; a ``"box"`` becomes a ``Box`` of
    uint8 (pixels, bounds 0..255) or float32 with the given shape and bounds."""
    if desc["kind"] == "discrete":
        return spaces.Discrete(desc["n"])
    shape = tuple(desc["shape"])
    if desc["dtype"] == "uint8":
        return spaces.Box(int(desc["low"]), int(desc["high"]), shape, np.uint8)
    return spaces.Box(np.float32(desc["low"]), np.float32(desc["high"]), shape, np.float32)
