"""Caps on the sizes a command-line user sets, checked before anything is allocated.

Every option whose value sets how long an output is (samples of a trajectory table, PVT points,
frequency points, simulated time, collocation segments, postures) is checked here against a fixed,
documented cap (docs/cli.md, "Validation and caps"). A value above its cap is a :class:`CapError`:
one line naming the option, the value and the cap, reported by the CLI as a usage error (exit 2).

The caps are generous for real work (a 1000 s move at 1 kHz, a 5-minute closed-loop simulation)
and keep the worst case within a few hundred MB of memory and a few minutes of work.
"""
from __future__ import annotations

import math

#: Rows of a trajectory or DFF table (``plan --out``/``--dff``): ceil(tm x rate) + 1.
MAX_TRAJECTORY_SAMPLES = 1_000_000
#: Points of a PVT table (``plan --pvt``): ceil(tm / pvt_period) + 1.
MAX_PVT_POINTS = 100_000
#: Collocation segments per move (``plan``, ``simulate``, ``reproduce`` ``--segments``).
MAX_SEGMENTS = 1_000
#: Frequency points of a Bode sweep (``bode --points``).
MAX_FREQUENCY_POINTS = 100_000
#: Simulated time of one closed-loop run [s] (trajectory + settle time; ``simulate``, ``reproduce --tm``).
MAX_SIMULATED_TIME = 300.0
#: Size of a trajectory CSV read by ``simulate --trajectory`` [bytes] (read whole into memory).
MAX_TRAJECTORY_FILE_BYTES = 256 * 2**20
#: Motion times in one ``reproduce --tm`` list.
MAX_TM_VALUES = 20
#: Postures of a ``tune-filters --theta2`` grid (the posture schedule's knot capacity, kMaxScheduleKnots).
MAX_TUNE_POSTURES = 16


class CapError(ValueError):
    """A size set by the user exceeds its documented cap."""


def samples(duration: float, rate: float) -> int:
    """Samples of a uniform grid from 0 to ``duration`` [s] inclusive at ``rate`` [Hz] (as
    :func:`ddscara.commands.time_grid` builds it), computed without allocating; may be huge."""
    x = duration * rate
    if not math.isfinite(x):
        return 2**63
    return max(int(math.ceil(x - 1e-9)), 1) + 1


def check(subject: str, count: float, cap: float, what: str, hint: str = "") -> None:
    """Raises CapError ``"<subject>: <count> <what>, above the cap of <cap>"`` if count > cap;
    ``subject`` names the option(s) and value(s), e.g. ``"--tm 1e+06 s at --rate 1000 Hz"``."""
    if not count <= cap:  # also catches NaN
        c = f"{count:.4g}" if isinstance(count, float) else f"{count}"
        cap_s = f"{cap:g}" if isinstance(cap, float) else f"{cap}"
        raise CapError(f"{subject}: {c} {what}, above the cap of {cap_s}"
                       + (f" ({hint})" if hint else "") + "; see docs/cli.md, validation and caps")
