"""``ddscara bode``: the open loop of one axis at a posture, without and with the filters."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Union

import numpy as np

from .. import caps
from ..io import write_csv, write_json
from ..units import DEG
from .common import (EXIT_OK, ROBOT_HELP, UserError, extension, load_robot, number, out_print, pos_int,
                     positive, require, require_files)

if TYPE_CHECKING:
    from .._ddscara import PlantConfig, Robot, ServoConfig
    from ..simtools import Bode

#: A value of margins.json: a figure, a flag or a list of figures.
MarginValue = Union[float, bool, list[float]]


def register(add: Callable[..., argparse.ArgumentParser]) -> None:
    """Adds the ``bode`` sub-command through ``add(name, help, description, examples)``."""
    bd = add("bode", "frequency response of an axis at a posture, with and without filters",
             """
             Computes the open-loop frequency response of the velocity loop of one axis at the posture θ2,
             without and with the servo's scheduled filters, its resonance peaks and margins, and writes
             a CSV and a PNG Bode plot into --out.
             """,
             ["ddscara bode --theta2 47 --out bode47/", "ddscara bode --theta2 90 --axis 0 --fmax 2000"])
    bd.add_argument("--theta2", type=number("--theta2"), default=47.0, metavar="DEG", help="elbow angle θ2 [deg] (default 47)")
    bd.add_argument("--axis", type=int, choices=(0, 1), default=1, help="axis (default 1, the elbow)")
    bd.add_argument("--robot", metavar="FILE", help=ROBOT_HELP)
    bd.add_argument("--servo", metavar="FILE", help="servo configuration (TOML); default: the paper's")
    bd.add_argument("--plant", metavar="FILE", help="plant configuration (TOML); default: the paper's")
    bd.add_argument("--fmin", type=positive("--fmin"), default=1.0, metavar="HZ", help="lowest frequency [Hz]")
    bd.add_argument("--fmax", type=positive("--fmax"), default=3000.0, metavar="HZ",
                    help="highest frequency [Hz] (default 3000)")
    bd.add_argument("--points", type=pos_int, default=600, metavar="N", help="frequency points (log spaced)")
    bd.add_argument("--out", metavar="DIR", default="bode_out", help="output directory (default bode_out)")
    bd.set_defaults(func=run)


def _entry(b: Bode, robot: Robot, servo: ServoConfig, plant: PlantConfig, theta2: float) -> dict[str, MarginValue]:
    """The margins of ``b`` and, for a servo without outer-loop divider, the exact stability of the
    sampled-data loop with both axes closed."""
    from .. import simtools as st  # noqa: PLC0415

    e: dict[str, MarginValue] = dict(st.margins_entry(b))
    if servo.outer_loop_divider == 1:
        sr = extension().closed_loop_stability(robot, servo, plant, theta2)
        e.update(stable=bool(sr.stable), spectral_radius=float(sr.spectral_radius),
                 dominant_Hz=float(sr.dominant_frequency),
                 slowest_mode_Hz=float(sr.slowest_mode_frequency),
                 slowest_mode_damping_ratio=float(sr.slowest_mode_damping_ratio))
    return e


def run(args: argparse.Namespace) -> int:
    """``ddscara bode``."""
    from .. import config as cfgmod  # noqa: PLC0415
    from .. import plotting as pl  # noqa: PLC0415 (matplotlib: only when a command plots)
    from .. import simtools as st  # noqa: PLC0415

    dd = extension()
    caps.check(f"--points {args.points}", args.points, caps.MAX_FREQUENCY_POINTS, "frequency points")
    robot, _, _ = load_robot(args.robot)
    j1 = robot.params.joints[1]
    th2 = args.theta2 * DEG
    if not (j1.position_min <= th2 <= j1.position_max):
        raise UserError(f"--theta2 {args.theta2:g}° is outside the elbow's joint limits "
                        f"[{j1.position_min / DEG:.1f}°, {j1.position_max / DEG:.1f}°]")
    if args.fmin >= args.fmax:
        raise UserError(f"--fmin {args.fmin:g} Hz must be below --fmax {args.fmax:g} Hz")
    require_files(("--servo", args.servo), ("--plant", args.plant))
    require("frequency_response", "ServoConfig.paper_default", "PlantConfig.paper_default")
    servo_on = cfgmod.load_servo(robot, args.servo)
    servo_off = cfgmod.load_servo(robot, args.servo)
    servo_off.filters_enabled = False
    plant = cfgmod.load_plant(robot, args.plant)
    f = np.logspace(np.log10(args.fmin), np.log10(args.fmax), args.points)
    on = st.frequency_response(dd, robot, servo_on, plant, th2, args.axis, f)
    off = st.frequency_response(dd, robot, servo_off, plant, th2, args.axis, f)
    peaks = st.peaks_of(off)
    if peaks is None:
        peaks = st.resonance_peaks(off.f, off.mag_db)
    out = Path(args.out)
    write_csv(out / "bode.csv", ["f_Hz", "mag_no_filters_dB", "phase_no_filters_deg", "mag_filters_dB",
                                 "phase_filters_deg"],
              [off.f, off.mag_db, off.phase_deg, np.interp(off.f, on.f, on.mag_db), np.interp(off.f, on.f, on.phase_deg)])
    m = {"theta2_deg": args.theta2, "axis": args.axis, "without_filters": _entry(off, robot, servo_off, plant, th2),
         "with_filters": _entry(on, robot, servo_on, plant, th2), "resonance_peaks_Hz_dB": peaks}
    write_json(out / "margins.json", m)
    pl.bode(out / "bode.png", f"Open loop of axis {args.axis} at θ2 = {args.theta2:g}°",
            [("without filters", off.f, off.mag_db, off.phase_deg, "off"),
             ("with filters", on.f, on.mag_db, on.phase_deg, "on")],
            margins={"without filters": st.margin_mark(off), "with filters": st.margin_mark(on)})
    for name, b, e in (("without filters", off, m["without_filters"]), ("with filters", on, m["with_filters"])):
        stab = (f"; sampled-data loop {'stable' if e['stable'] else 'UNSTABLE'} (spectral radius "
                f"{e['spectral_radius']:.5f}, {e['dominant_Hz']:.0f} Hz; slowest mode {e['slowest_mode_Hz']:.3g} Hz, "
                f"ζ = {e['slowest_mode_damping_ratio']:.3f})") if "stable" in e else ""
        xs = ", ".join(f"{fx:.4g} Hz ({px:.3g}°)" for fx, px in zip(e["crossings_Hz"], e["crossing_phase_margins_deg"]))
        out_print(f"{name}: phase margin {b.phase_margin_deg:.3g}° at the crossover {b.crossover_hz:.4g} Hz "
                  f"(0 dB crossings: {xs or 'none'}), gain margin {b.gain_margin_db:.3g} dB{stab}")
    out_print("resonance peaks (no filters): " + (", ".join(f"{fp:.4g} Hz ({mp:+.1f} dB)" for fp, mp in peaks) or "none"))
    out_print(f"wrote {out / 'bode.csv'}, {out / 'margins.json'}, {out / 'bode.png'}")
    return EXIT_OK
