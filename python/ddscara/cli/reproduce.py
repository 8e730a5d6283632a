"""``ddscara reproduce``: the seed's whole study on a robot, as a report (:mod:`ddscara.reproduce`)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable

from .. import caps
from .common import EXIT_FAILED, EXIT_OK, ROBOT_HELP, UserError, load_robot, out_print, pos_int, positive


def register(add: Callable[..., argparse.ArgumentParser]) -> None:
    """Adds the ``reproduce`` sub-command through ``add(name, help, description, examples)``."""
    r = add("reproduce", "run the seed's whole study and write a report",
            """
            Runs the study of Liu et al. (2024) on a robot and writes DIR/report.md, DIR/report.html,
            PNG figures and the data behind each figure (CSV/JSON): coupling (Figs. 3-4), Table 2 with
            Figs. 9-10, Bode plot and filters (Fig. 13), DFF on/off (Fig. 14) and the square task
            (Figs. 16-20, Table 6). Exit status 1 if any section failed (the report says which and why).
            """,
            ["ddscara reproduce --out out/", "ddscara reproduce --robot my_arm.toml --out my_report/",
             "ddscara reproduce --quick --out /tmp/preview   # fewer segments, two motion times"])
    r.add_argument("--robot", metavar="FILE", help=ROBOT_HELP)
    r.add_argument("--out", metavar="DIR", default="out", help="output directory (default: out)")
    r.add_argument("--quick", action="store_true",
                   help="reduced setting: 20 collocation segments, tm = 0.3 and 0.4 s, shorter Bode sweep")
    r.add_argument("--segments", type=pos_int, metavar="N", help="collocation segments per move (default 50)")
    r.add_argument("--tm", type=positive("--tm"), nargs="+", metavar="S", help="motion times of the square task [s]")
    r.add_argument("--only", nargs="+", metavar="SECTION",
                   help="run only these sections (and those they need: table2_dcm needs table2_scurve): "
                        "coupling table2_scurve table2_dcm bode dff square")
    r.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")
    r.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs the seed's study and writes the report."""
    from .. import reproduce as rp  # noqa: PLC0415

    robot, label, source = load_robot(args.robot)
    sections = None
    if args.only:
        bad = [s for s in args.only if s not in rp.SECTION_KEYS]
        if bad:
            raise UserError(f"--only: unknown section(s) {', '.join(bad)} (choose from {', '.join(rp.SECTION_KEYS)})")
        sections = tuple(args.only)
    if args.segments is not None:
        caps.check(f"--segments {args.segments}", args.segments, caps.MAX_SEGMENTS, "collocation segments")
    if args.tm:
        caps.check(f"--tm ({len(args.tm)} values)", len(args.tm), caps.MAX_TM_VALUES, "motion times")
        for tm in args.tm:  # the square task: four moves of tm, each followed by a 0.1 s rest, + settle
            caps.check(f"--tm {tm:g} s", 4 * (tm + 0.1) + 0.2, caps.MAX_SIMULATED_TIME, "s of simulated time "
                       "(square task: 4 moves, 4 rests of 0.1 s, settle time)")
    settings = rp.Settings.make(quick=args.quick, segments=args.segments, sections=sections,
                                tm_list=tuple(args.tm) if args.tm else None)
    res = rp.run(robot, Path(args.out), settings, robot_label=label, robot_source=source, quiet=args.quiet)
    if not args.quiet:
        out_print(f"report: {res.report_md} and {res.report_html} ({res.seconds:.1f} s)")
    if res.errors:
        for k, m in res.errors:
            print(f"ddscara reproduce: error: section {k} failed: {m}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
