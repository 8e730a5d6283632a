"""Runs the sections of a report into a folder: the robot's file, each section (its failure an error
block, never a skip), the key figures, ``summary.json``, ``report.md`` and ``report.html``."""
from __future__ import annotations

import hashlib
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Callable, Sequence

from ..io import atomic_write_text, write_json
from ..progress import Progress
from ..report import Error, Heading, Paragraph, Report, Table
from ..simtools import MissingApiError
from .context import Context, Settings
from .seed import SEED, seed_saving_pct

if TYPE_CHECKING:
    from .._ddscara import Robot

#: A section: (key, title, run(ctx, report)).
Section = tuple[str, str, Callable[[Context, Report], None]]


@dataclass
class RunResult:
    """Outcome of :func:`ddscara.reproduce.run`."""

    report_md: Path
    report_html: Path
    summary: dict[str, Any]  #: summary.json's content (JSON values)
    errors: list[tuple[str, str]]
    seconds: float

    @property
    def ok(self) -> bool:
        """True when every section ran."""
        return not self.errors


def headline_rows(summary: dict[str, Any]) -> list[list[str]]:
    """The report's key figures beside the seed's, from whatever sections ran."""
    rows: list[list[str]] = []
    t2 = SEED["table2"]
    c = summary.get("coupling")
    if c:
        lo, hi = (int(SEED["coupling_ratios"][k]) for k in (0, -1))
        rows.append([f"Coupling on axis 0, peak torque N = {lo} vs N = {hi} (Figs. 3–4)",
                     f"{c['peak_Nm'][str(lo)]:.3g} vs {c['peak_Nm'][str(hi)]:.3g} N·m", "falls with N (no numbers)"])
    t = summary.get("table2_scurve")
    if t:
        rows.append(["S-curve loss A → B, DDSCARA / reducer (Table 2)",
                     f"{t['DDSCARA']['total_J']:.3g} / {t['Reducer']['total_J']:.3g} J",
                     f"{t2[('S-curve', 'DDSCARA')][2]:g} / {t2[('S-curve', 'Reducer')][2]:g} J"])
    d = summary.get("table2_dcm")
    if d:
        rows.append(["DCM saving A → B, DDSCARA / reducer (Table 2)",
                     f"{d['DDSCARA']['saving_pct']:.1f} / {d['Reducer']['saving_pct']:.1f} %",
                     f"{seed_saving_pct('DDSCARA'):.1f} / {seed_saving_pct('Reducer'):.1f} %"])
    b = summary.get("bode")
    if b:
        w = min(b["over_postures"]["scheduled filters"]["worst_phase_margin_deg"])
        rows.append([f"Elbow at θ2 = {SEED['bode_theta2_deg']:g}°: phase margin without / with the scheduled filters; "
                     "worst over θ2 (Fig. 13)",
                     f"{b['without_filters']['phase_margin_deg']:.1f}° "
                     f"({'unstable' if not b['without_filters']['stable'] else 'stable'}) / "
                     f"{b['with_filters']['phase_margin_deg']:.1f}°; {w:.1f}°",
                     f"resonance / about {SEED['bode_phase_margin_deg']:g}°"])
    f = summary.get("dff")
    if f and "mae_ratio_off_over_elastic" in f:
        r, rl = f["mae_ratio_off_over_elastic"], f["mae_link_ratio_off_over_elastic"]
        rows.append(["Position error reduction by the default (elastic) DFF, axis 0 / axis 1, encoder side; link "
                     "side (Fig. 14)", f"×{r[0]:.1f} / ×{r[1]:.1f}; link ×{rl[0]:.1f} / ×{rl[1]:.1f}",
                     f"about ×{SEED['dff_error_ratio']:g} (encoder)"])
    q = summary.get("square", {}).get("by_tm", {})
    for tm, red in SEED["fig20_loss_reduction_pct"].items():
        key = f"{tm:g}"
        if key in q:
            rows.append([f"Square task at tm = {key} s: loss reduction by the DCM (Fig. 20)",
                         f"{q[key]['loss_reduction_pct']:.1f} %", f"{red:.1f} %"])
            m = q[key]["mae_decrease_pct"]
            seed_m = SEED["table6_decrease_pct"][tm]
            rows.append([f"Square task at tm = {key} s: MAE decrease axis 0 / axis 1 (Table 6)",
                         f"{m[0]:.1f} / {m[1]:.1f} %", f"{seed_m[0]:.1f} / {seed_m[1]:.1f} %"])
    return rows


def with_needs(keys: Sequence[str], section_keys: Sequence[str], needs: dict[str, tuple[str, ...]]) -> tuple[str, ...]:
    """The sections ``keys`` and every section they need (``needs``), in report order."""
    want: set[str] = set()
    todo = list(keys)
    while todo:
        k = todo.pop()
        if k not in want:
            want.add(k)
            todo.extend(needs.get(k, ()))
    return tuple(k for k in section_keys if k in want)


def run_into(dd: ModuleType, robot: Robot, out: Path, settings: Settings, robot_label: str, robot_source: str,
             quiet: bool, selected: Sequence[Section]) -> RunResult:
    """Runs the ``selected`` sections, writing everything into ``out`` (the staging folder)."""
    t0 = time.monotonic()
    ctx = Context(dd=dd, robot=robot, robot_label=robot_label, out=out, settings=settings)
    rep = Report("ddscara — reproduction of Liu et al. (IEEE Access 2024)")
    toml = robot.to_toml()
    digest = hashlib.sha256(toml.encode()).hexdigest()[:12]
    atomic_write_text(out / "robot_used.toml", toml)
    ctx.files.append("robot_used.toml")
    rep.add(Paragraph(
        f"Robot: {robot_label}{f' (`{robot_source}`)' if robot_source else ''}, parameters written to "
        f"[`robot_used.toml`](robot_used.toml) (sha256 {digest}…). ddscara {dd.__version__}, "
        f"{'quick' if settings.quick else 'full'} setting: {settings.segments} collocation segments, "
        f"tm ∈ {{{', '.join(f'{x:g}' for x in settings.tm_list)}}} s, {settings.bode_points} Bode points. "
        "Every figure and table stands beside the seed's value where the paper gives one; the sentences marked "
        "*Agreement* / *Difference* are computed from the data of this run."))
    errors: list[tuple[str, str]] = []
    with Progress(len(selected), quiet=quiet) as prog:
        ctx.prog = prog
        for key, title, fn in selected:
            prog.label(title)
            n_before = len(rep.blocks)
            try:
                fn(ctx, rep)
            except Exception as e:  # noqa: BLE001 - every failure is reported, none is swallowed
                msg = f"{type(e).__name__}: {e}"
                if not isinstance(e, MissingApiError):
                    tb = traceback.extract_tb(e.__traceback__)
                    if tb:
                        msg += f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})"
                if not any(isinstance(b, Heading) for b in rep.blocks[n_before:]):
                    rep.add(Heading(title))
                rep.add(Error(title, msg))
                errors.append((key, msg))
            prog.step()
    seconds = time.monotonic() - t0
    rows = headline_rows(ctx.summary)
    if rows:
        rep.blocks[1:1] = [Table(["key figure", "this run", "seed"], rows, "Key figures (details in each section)")]
    if errors:
        rep.blocks.insert(1, Error("this run", f"{len(errors)} of {len(selected)} sections failed: "
                                   + "; ".join(k for k, _ in errors) + " (details in each section)."))
    summary = {"ok": not errors, "errors": {k: m for k, m in errors}, "sections": [k for k, _, _ in selected],
               "quick": settings.quick, "segments": settings.segments, "tm_list": list(settings.tm_list),
               "robot_sha256_12": digest, **ctx.summary}
    write_json(out / "summary.json", summary)
    md = atomic_write_text(out / "report.md", rep.to_markdown())
    html_path = atomic_write_text(out / "report.html", rep.to_html(base_dir=out))
    return RunResult(md, html_path, summary, errors, seconds)
