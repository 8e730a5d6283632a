"""``ddscara defaults``: a complete default robot, servo or plant file to start from."""
from __future__ import annotations

import argparse
import sys
from typing import Callable

from .common import EXIT_OK, ROBOT_HELP, extension, load_robot, out_print, require


def register(add: Callable[..., argparse.ArgumentParser]) -> None:
    """Adds the ``defaults`` sub-command through ``add(name, help, description, examples)``."""
    df = add("defaults", "write a complete default robot, servo or plant file to start from",
             """
             Prints (or writes with --out) every field of the default configuration for the robot:
             the robot file itself, ServoConfig.paper_default or PlantConfig.paper_default, as TOML with
             the unit of each field in a comment. Edit the copy and pass it with --robot / --servo / --plant.
             """,
             ["ddscara defaults servo --out my_servo.toml", "ddscara defaults plant --robot my_arm.toml",
              "ddscara defaults robot > my_arm.toml"])
    df.add_argument("kind", choices=("robot", "servo", "plant"), help="which configuration")
    df.add_argument("--robot", metavar="FILE", help=ROBOT_HELP)
    df.add_argument("--out", metavar="FILE", help="output file (default: standard output)")
    df.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Writes a complete default configuration file."""
    from .. import config as cfgmod  # noqa: PLC0415

    dd = extension()
    robot, label, _ = load_robot(args.robot)
    if args.kind == "robot":
        text = robot.to_toml()
    elif args.kind == "servo":
        require("ServoConfig.paper_default")
        text = cfgmod.config_toml(dd.ServoConfig.paper_default(robot), header=(
            f"ddscara servo configuration: ServoConfig.paper_default for {label}.\n"
            "SI units (angles rad, rates rad/s, currents A, voltages V, frequencies Hz unless the comment says rad/s).\n"
            "Use with --servo FILE; a file may also give only the keys it changes. Field reference: docs/config.md."))
    else:
        require("PlantConfig.paper_default")
        text = cfgmod.config_toml(dd.PlantConfig.paper_default(robot), header=(
            f"ddscara plant configuration: PlantConfig.paper_default for {label}.\n"
            "SI units. Use with --plant FILE; a file may also give only the keys it changes. Field reference: docs/config.md."))
    if args.out:
        from ..io import atomic_write_text  # noqa: PLC0415

        atomic_write_text(args.out, text)
        out_print(f"wrote {args.out}")
    else:
        sys.stdout.write(text)
    return EXIT_OK
