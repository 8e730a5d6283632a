"""ddscara: motion-control core for direct-drive SCARA arms.

Model, kinematics and dynamics (Liu et al. 2024, eqs. 1-28), dynamics feedforward (eq. 25),
jerk-limited S-curve moves (Fig. 8), copper loss (eq. 29) and, where built, the servo, the
minimum-copper-loss planner and the closed-loop simulator. SI units everywhere.
"""
from __future__ import annotations

import os as _os

# Developer builds (plain CMake) put the extension in <build>/python/ddscara_ext; installed
# wheels carry it inside this package.
_ext_dir = _os.environ.get("DDSCARA_EXT_DIR")
if _ext_dir:
    __path__.append(_ext_dir)  # type: ignore[name-defined]  # noqa: F821

from ._ddscara import *  # noqa: E402,F401,F403
from ._ddscara import __version__  # noqa: E402,F401

__all__ = [name for name in dir() if not name.startswith("_")]
