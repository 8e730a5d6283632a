"""``ddscara reproduce``: the seed's study (Liu et al., IEEE Access 2024) on a robot, as a report.

Sections (each needs only the parts of the extension it uses; a missing part or a failure is
reported loudly in the report and makes :func:`run` return a non-zero status):

1. Coupling disturbance of axis 1 on axis 0 for N = 1, 20, 100 (Figs. 3-4)         core only
2. Table 2, S-curve rows: copper loss of the A -> B move, DDSCARA and reducer        core only
3. Table 2, DCM rows, with the currents and paths of Figs. 9-10                    planner
4. Bode plot of the elbow (axis 1) at θ2 = 47°, without / with the filters (Fig. 13) servo + simulator
5. DFF off / on: position error and currents (Fig. 14)                             servo + simulator
6. Square task for several tm, S-curve vs DCM in closed loop (Figs. 16-20, Table 6) servo + simulator + planner

Every figure is written as PNG with the data behind it as CSV, every table as CSV, and the key
figures of the whole run as ``summary.json``. Sentences comparing with the seed are computed
from the data (:func:`compare_value` and friends), never written in; the seed's figures are in
one table, :data:`SEED` (:mod:`.seed`).

Layout: one module per section (:mod:`.coupling`, :mod:`.table2` (sections 2 and 3),
:mod:`.bode`, :mod:`.dff`, :mod:`.square`), each with ``compute(ctx) -> <a dataclass>`` (the
numbers, no files) and ``render(result, ctx, report)`` (files, plots, prose); :mod:`.context`
(settings, the run's context, derived arms, comparison sentences); :mod:`.runner` (the run and
its summary). A section's variants (another feedforward in :mod:`.dff`, another DCM in
:mod:`.square`) are entries of that module's ``VARIANTS`` / ``METHODS`` list.
"""
from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Optional, Sequence

from ..io import commit_staged_dir, discard_staging_dir, staging_dir
from ..report import Heading, Report
from ..units import DEG
from . import bode, coupling, dff, square, table2
from .context import (MOTOR_FIELDS, Context, Settings, compare_direction, compare_value, currents, fmt, pct_change,
                      reach_annulus, reducer_variant, sample, with_ratio)
from .runner import RunResult, Section, headline_rows, run_into
from .seed import SEED

if TYPE_CHECKING:
    from .._ddscara import Robot

__all__ = ["DEG", "MOTOR_FIELDS", "SECTIONS", "SECTION_KEYS", "SECTION_NEEDS", "SEED", "Context", "RunResult",
           "Settings", "compare_direction", "compare_value", "currents", "fmt", "headline_rows", "pct_change",
           "reach_annulus", "reducer_variant", "run", "sample", "section_bode", "section_coupling", "section_dff",
           "section_square", "section_table2_dcm", "section_table2_scurve", "with_needs", "with_ratio"]


# Each section: its heading first (so that a failure stands under it), then compute, then render.
def section_coupling(ctx: Context, rep: Report) -> None:
    """Figs. 3-4: θ1 held at 0, θ2 0 -> 90° in 400 ms; axis-0 motor torque for N = 1, 20, 100."""
    rep.add(Heading(coupling.heading()))
    coupling.render(coupling.compute(ctx), ctx, rep)


def section_table2_scurve(ctx: Context, rep: Report) -> None:
    """Table 2, S-curve rows: loss of the A -> B move for the DDSCARA and the reducer SCARA."""
    rep.add(Heading(table2.heading_scurve()))
    table2.render_scurve(table2.compute_scurve(ctx), ctx, rep)


def section_table2_dcm(ctx: Context, rep: Report) -> None:
    """Table 2, DCM rows, and Figs. 9-10 (currents and paths of both methods and both arms)."""
    rep.add(Heading(table2.heading_dcm()))
    table2.render_dcm(table2.compute_dcm(ctx), ctx, rep)


def section_bode(ctx: Context, rep: Report) -> None:
    """Fig. 13: open loop of the elbow at θ2 = 47° without filters, with the low-pass only and with the
    preset's scheduled filters; stability over the postures; the tuner rerun."""
    rep.add(Heading(bode.heading()))
    bode.render(bode.compute(ctx), ctx, rep)


def section_dff(ctx: Context, rep: Report) -> None:
    """Fig. 14: closed-loop position error and currents with the DFF off and on."""
    rep.add(Heading(dff.heading()))
    dff.render(dff.compute(ctx), ctx, rep)


def section_square(ctx: Context, rep: Report) -> None:
    """Figs. 16-20 and Table 6: the square task in closed loop, S-curve vs DCM, several tm."""
    rep.add(Heading(square.heading()))
    square.render(square.compute(ctx), ctx, rep)


SECTIONS: list[Section] = [
    ("coupling", "Coupling disturbance (Figs. 3–4)", section_coupling),
    ("table2_scurve", "Table 2, S-curve rows", section_table2_scurve),
    ("table2_dcm", "Table 2, DCM rows, Figs. 9–10", section_table2_dcm),
    ("bode", "Bode plot and filters (Fig. 13)", section_bode),
    ("dff", "Dynamics feedforward (Fig. 14)", section_dff),
    ("square", "Square task (Figs. 16–20, Table 6)", section_square),
]
SECTION_KEYS: tuple[str, ...] = tuple(k for k, _, _ in SECTIONS)
#: Sections that use another section's results (the DCM rows compare with the S-curve rows).
SECTION_NEEDS: dict[str, tuple[str, ...]] = {"table2_dcm": ("table2_scurve",)}


def with_needs(keys: Sequence[str]) -> tuple[str, ...]:
    """The sections ``keys`` and every section they need (:data:`SECTION_NEEDS`), in report order."""
    from .runner import with_needs as closure  # noqa: PLC0415

    return closure(keys, SECTION_KEYS, SECTION_NEEDS)


def run(
    robot: Robot,
    out: Path,
    settings: Settings,
    *,
    robot_label: str = "the embedded default robot",
    robot_source: str = "",
    quiet: bool = False,
    dd: Optional[ModuleType] = None,
) -> RunResult:
    """Runs every selected section, writes the report, figures, data and ``summary.json`` into ``out``.

    A section that raises (missing API, solver failure, ...) is reported as an error block in the
    report and in the result; the other sections still run. ``settings.sections`` runs with the
    sections they need (:data:`SECTION_NEEDS`). Everything is written into a staging folder beside
    ``out`` that replaces ``out``'s contents only when the run is complete
    (:func:`ddscara.io.commit_staged_dir`): an interrupted run leaves ``out`` as it was.
    """
    if dd is None:
        import ddscara  # noqa: PLC0415

        dd = ddscara
    # SECTIONS is read here, at call time: a caller may replace the list (the tests do).
    selected = [s for s in SECTIONS if settings.sections is None or s[0] in with_needs(settings.sections)]
    final = Path(out)
    staged = staging_dir(final)
    try:
        res = run_into(dd, robot, staged, settings, robot_label, robot_source, quiet, selected)
        commit_staged_dir(staged, final)
    except BaseException:
        discard_staging_dir(staged)
        raise
    return RunResult(final / res.report_md.name, final / res.report_html.name, res.summary, res.errors, res.seconds)
