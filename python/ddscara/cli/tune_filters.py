"""``ddscara tune-filters``: filters on the resonances, the θ2 schedule written into the servo file."""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Callable

import numpy as np

from .. import caps
from .. import simtools as st
from ..units import DEG
from .common import EXIT_OK, ROBOT_HELP, UserError, cpp_default, extension, load_robot, number, out_print, require


def _max_filters() -> int:
    """Resonance filters one bank holds: the build's ``MAX_FILTERS`` (the CMake option
    DDSCARA_MAX_FILTERS) less slot 0, the low-pass; 5 when the servo is not built (``--help`` works)."""
    dd = extension()
    return 5 if st.missing(dd, "MAX_FILTERS") else int(dd.MAX_FILTERS) - 1


def register(add: Callable[..., argparse.ArgumentParser]) -> None:
    """Adds the ``tune-filters`` sub-command through ``add(name, help, description, examples)``."""
    tf = add("tune-filters", "place filters at the resonances and write the θ2 schedule",
             """
             Finds the resonance peaks of each axis over a grid of postures θ2 (filters off), places
             Bi-Quad filters (eq. 24) on them and writes the resulting θ2 schedules into the servo
             configuration file (--servo, updated in place atomically, or --output). By default the
             model chooses each filter's shape (notch, gain-lowering Bi-Quad or none) for the smallest
             worst-case peak sensitivity of both axes over the grid, keeping the sampled-data loop
             stable at every grid posture; --heuristic uses shapes from the peak widths instead.
             """,
             ["ddscara tune-filters --servo servo.toml", "ddscara tune-filters --servo servo.toml --output tuned.toml"
              " --theta2 -150:150:13", "ddscara bode --servo servo.toml --theta2 47"])
    tf.add_argument("--servo", metavar="FILE", required=True,
                    help="servo configuration (TOML) to update; created from the paper's defaults if absent")
    tf.add_argument("--output", metavar="FILE", help="write the tuned configuration here instead of --servo")
    tf.add_argument("--robot", metavar="FILE", help=ROBOT_HELP)
    tf.add_argument("--plant", metavar="FILE", help="plant configuration (TOML); default: the paper's")
    tf.add_argument("--theta2", metavar="A:B:N", default=None,
                    help="posture grid: N points from A to B degrees (default: 9 over the elbow's joint range)")
    tf.add_argument("--min-frequency", type=number("--min-frequency"),
                    default=float(cpp_default("TuneFiltersOptions", "min_frequency", 0.0)), metavar="HZ",
                    help="ignore resonance peaks below this frequency [Hz] (default 0: none)")
    max_filters = _max_filters()
    tf.add_argument("--max-filters", type=int, choices=range(1, max_filters + 1),
                    default=int(cpp_default("TuneFiltersOptions", "max_filters", 3)), metavar="N",
                    help=f"resonances treated per axis, 1 … {max_filters} (default 3)")
    tf.add_argument("--heuristic", choices=("notch", "compensate"), default=None,
                    help="shapes from the peak widths instead of the model-based search: notches, or two-mass "
                         "compensating Bi-Quads (zero at the resonance, pole at the anti-resonance)")
    tf.add_argument("--no-low-pass", action="store_true", help="drop the low-pass of slot 0 (default: keep it)")
    tf.add_argument("--force", action="store_true",
                    help="write the configuration even if the tuned loop is not stable at every grid posture")
    tf.set_defaults(func=run)


def parse_grid(text: str) -> np.ndarray:
    """'A:B:N' [deg] -> N angles [rad] from A to B."""
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise UserError(f"--theta2 '{text}': expected A:B:N (degrees, degrees, count), e.g. 0:150:11") from None
    if n < 2 or not (math.isfinite(a) and math.isfinite(b)) or b <= a:
        raise UserError(f"--theta2 '{text}': need B > A and N >= 2")
    caps.check(f"--theta2 '{text}'", n, caps.MAX_TUNE_POSTURES, "postures",
               "the posture schedule holds at most this many knots")
    return np.linspace(a, b, n) * DEG


def run(args: argparse.Namespace) -> int:
    """``ddscara tune-filters``."""
    from .. import config as cfgmod  # noqa: PLC0415

    dd = extension()
    robot, _, _ = load_robot(args.robot)
    j1 = robot.params.joints[1]
    grid = (parse_grid(args.theta2) if args.theta2 is not None
            else np.linspace(j1.position_min, j1.position_max, 9))
    if grid[0] < j1.position_min - 1e-12 or grid[-1] > j1.position_max + 1e-12:
        raise UserError(f"--theta2 {args.theta2}: the grid leaves the elbow's joint limits "
                        f"[{j1.position_min / DEG:.1f}°, {j1.position_max / DEG:.1f}°]")
    if args.min_frequency < 0:
        raise UserError(f"--min-frequency {args.min_frequency:g} Hz must be >= 0")
    if args.plant is not None and not Path(args.plant).is_file():
        raise UserError(f"--plant: no such file: {args.plant}")
    require("tune_filters_detailed", "ServoConfig.paper_default", "PlantConfig.paper_default")
    plant = cfgmod.load_plant(robot, args.plant)
    base = cfgmod.load_servo(robot, args.servo if Path(args.servo).is_file() else None)
    base.filters_enabled = False
    res = dd.tune_filters_detailed(robot, base, plant, theta2_grid=[float(x) for x in grid],
                                   max_filters=args.max_filters, min_frequency=args.min_frequency,
                                   keep_low_pass=not args.no_low_pass, optimize_shape=args.heuristic is None,
                                   compensate_antiresonance=args.heuristic == "compensate")
    tuned = res.servo
    tuned.filters_enabled = True
    target = Path(args.output or args.servo)
    if not res.stable and not args.force:
        raise UserError(f"the tuned loop is NOT stable at every grid posture (largest spectral radius "
                        f"{res.max_spectral_radius:.5f}); not writing {target} (--force writes it anyway)")
    how = "model-based shape search" if args.heuristic is None else f"{args.heuristic} heuristic"
    cfgmod.dump_config(tuned, target, header=(
        "ddscara servo configuration (SI units; field reference: docs/config.md).\n"
        f"Filters placed by `ddscara tune-filters` ({how}) on {len(grid)} postures θ2 from "
        f"{np.degrees(grid[0]):g} to {np.degrees(grid[-1]):g} deg."))
    pm, ms = res.worst_phase_margin_deg, res.worst_peak_sensitivity_db
    stable = "stable" if res.stable else "NOT stable"
    out_print(f"tuned filter schedules ({how}) on {len(grid)} postures from {np.degrees(grid[0]):g}° to "
              f"{np.degrees(grid[-1]):g}°: loop {stable} at every grid posture, worst phase margin "
              f"{pm[0]:.1f}° / {pm[1]:.1f}°, worst peak sensitivity {ms[0]:.2f} / {ms[1]:.2f} dB (axis 0 / 1); "
              f"wrote {target}")
    return EXIT_OK
