"""Where rlrt plugins are looked for from Python."""

from __future__ import annotations

import os

#: The wheel's own copies of the default env plugins (searched after ``RLRT_PLUGIN_PATH``).
PACKAGE_PLUGIN_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "plugins")


def package_dirs() -> list[str]:
    """The package's plugin directories, passed to the extension module, which searches
    ``RLRT_PLUGIN_PATH`` first and these next."""
    return [PACKAGE_PLUGIN_DIR] if os.path.isdir(PACKAGE_PLUGIN_DIR) else []


def build_seed(seed: int | None) -> int:
    """The seed an env is built with: ``seed``, or fresh entropy when it is ``None`` (as an
    unseeded Gymnasium env draws its tracks from entropy)."""
    if seed is not None:
        return int(seed)
    import numpy as np

    return int(np.random.SeedSequence().entropy) % (1 << 64)
