"""The ``ddscara`` command line: ``reproduce``, ``plan``, ``simulate``, ``bode``, ``tune-filters``, ``sweep``,
``defaults``.

Every user mistake (bad file, unreachable point, wrong units, missing option) ends in ONE line on
standard error, ``ddscara <command>: error: ...``, and a non-zero exit status; tracebacks are
reserved for bugs (set ``DDSCARA_DEBUG=1`` to see them for user errors too).

Exit status: 0 success, 1 the work ran but failed (a report section, a solver), 2 usage or input
error, 3 this build of the extension lacks a needed component.

Layout: :mod:`.common` (exit statuses, errors, robot loading, component probing, value types),
:mod:`.parser` (the parser, assembled from the commands), one module per command (:mod:`.plan`,
:mod:`.simulate`, :mod:`.bode`, :mod:`.tune_filters`, :mod:`.reproduce`, :mod:`.sweep`,
:mod:`.defaults`), each with ``register(add)`` (its options) and ``run(args)`` (its body, returning
the exit status). The commands import :mod:`.common` only, never each other or this module.
"""
from __future__ import annotations

import os
import sys
from typing import Optional

from ..units import DEG
from . import bode, defaults, plan, simulate, sweep, tune_filters
from . import reproduce as _reproduce_cmd
from .common import (EXIT_FAILED, EXIT_MISSING, EXIT_OK, EXIT_USAGE, MissingComponent, UserError, default_robot_path,
                     load_robot, number, one_line, out_print, parse_point, pos_int, positive, require, to_joint)
from .parser import build_parser, join_negative_values

__all__ = ["DEG", "EXIT_FAILED", "EXIT_MISSING", "EXIT_OK", "EXIT_USAGE", "MissingComponent", "UserError",
           "build_parser", "default_robot_path", "load_robot", "main", "number", "one_line", "out_print",
           "parse_point", "pos_int", "positive", "require", "to_joint"]

# The command bodies under their former names (``ddscara.cli.cmd_plan`` ...).
cmd_reproduce = _reproduce_cmd.run
cmd_plan = plan.run
cmd_simulate = simulate.run
cmd_bode = bode.run
cmd_tune_filters = tune_filters.run
cmd_sweep = sweep.run
cmd_defaults = defaults.run


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point of the ``ddscara`` console script; returns the exit status (130 after Ctrl-C,
    also when it comes inside a long call into the extension: :mod:`ddscara.interrupt`)."""
    try:
        from ..interrupt import cli_guard  # noqa: PLC0415

        with cli_guard():
            return _main(argv)
    except KeyboardInterrupt:  # before the command started (imports, parsing) or as it ended
        print("ddscara: interrupted", file=sys.stderr)
        return 130


def _main(argv: Optional[list[str]]) -> int:
    parser = build_parser()
    argv = join_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, --version, usage errors (already printed)
        return int(e.code) if isinstance(e.code, int) else EXIT_USAGE
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    prog = f"ddscara {args.command}"
    from ..interrupt import set_label  # noqa: PLC0415

    set_label(prog)
    debug = os.environ.get("DDSCARA_DEBUG", "") not in ("", "0")
    try:
        return int(args.func(args))
    except MissingComponent as e:
        print(f"{prog}: error: {one_line(str(e))}", file=sys.stderr)
        return EXIT_MISSING
    except UserError as e:
        if debug:
            raise
        print(f"{prog}: error: {one_line(str(e))}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, OSError) as e:
        # ConfigError / RobotFileError derive from ValueError: bad configuration files, bad values.
        if debug:
            raise
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        print(f"{prog}: error: {one_line(msg)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
