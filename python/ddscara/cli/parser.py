"""The ``ddscara`` argument parser: one sub-command per module of :mod:`ddscara.cli`, each adding
its own options (``register``); errors are one line and exit status 2."""
from __future__ import annotations

import argparse
import re
import textwrap
from typing import NoReturn, Sequence

from . import bode, defaults, plan, reproduce, simulate, sweep, tune_filters
from .common import EXIT_USAGE, one_line

#: The sub-command modules in the order ``ddscara --help`` lists them.
COMMANDS = (reproduce, plan, simulate, bode, tune_filters, sweep, defaults)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def _fmt(prog: str) -> argparse.HelpFormatter:
    return argparse.RawDescriptionHelpFormatter(prog, max_help_position=32, width=100)


def _examples(*lines: str) -> str:
    return "examples:\n" + "\n".join("  " + ln for ln in lines)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (exposed for documentation and tests)."""
    p = _Parser(prog="ddscara", formatter_class=_fmt,
                description="Motion-control core for direct-drive SCARA arms (Liu et al., IEEE Access 2024).",
                epilog=_examples("ddscara reproduce --out out/",
                                 "ddscara plan --from 0.18,0.10 --to 0.275,0.27 --tm 0.4 --out move.csv",
                                 "ddscara <command> --help"))
    from .. import __version__ as version  # type: ignore[attr-defined]  # noqa: PLC0415

    p.add_argument("--version", action="version", version=f"ddscara {version}")
    sub = p.add_subparsers(dest="command", metavar="<command>", parser_class=_Parser)

    def add(name: str, help_: str, desc: str, examples: Sequence[str]) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help_, description=textwrap.dedent(desc).strip(), formatter_class=_fmt,
                              epilog=_examples(*examples))

    for command in COMMANDS:
        command.register(add)
    return p


#: Options whose value may start with a minus sign (a negative number).
_VALUE_OPTIONS = ("--from", "--to", "--tm", "--theta2", "--alpha", "--beta")


def join_negative_values(argv: list[str]) -> list[str]:
    """``--from -30,118`` -> ``--from=-30,118``: argparse would take "-30,118" for an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in _VALUE_OPTIONS and i + 1 < len(argv) and re.match(r"^-[\d.]", argv[i + 1]):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out
