"""Figures of the report and of the CLI commands (matplotlib, Agg backend, PNG).

Every plot function takes numpy arrays in SI units (converted for display where a figure reads
better in degrees, Hz or mm; the axis labels state the unit), writes one PNG atomically and
returns its path. Seed values are drawn as black markers or dashed lines labelled "seed".
PNG files carry no timestamp, so re-running yields identical bytes.
"""
from __future__ import annotations

import io as _io
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402
from cycler import cycler  # noqa: E402

from .io import PathLike, atomic_write_bytes  # noqa: E402

#: Colour per curve family, stable across figures.
COLORS: dict[str, str] = {
    "scurve": "#1f5fa8",
    "dcm": "#d9541e",
    "ddscara": "#1f5fa8",
    "reducer": "#6a9a2f",
    "off": "#b03a5b",
    "on": "#1f8a70",
    "ref": "#555555",
    "seed": "#000000",
}
_CYCLE = ["#1f5fa8", "#d9541e", "#6a9a2f", "#8e44ad", "#b8860b", "#17a2b8"]

_STYLE: Any = {  # matplotlib rcParams
    "figure.dpi": 100,
    "savefig.dpi": 110,
    "font.size": 10,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "axes.grid": True,
    "grid.alpha": 0.35,
    "grid.linestyle": "-",
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.fontsize": 8.5,
    "legend.framealpha": 0.85,
    "lines.linewidth": 1.5,
    "axes.prop_cycle": cycler(color=_CYCLE),
}


def save(fig: "plt.Figure", path: PathLike) -> Path:
    """Writes ``fig`` as PNG atomically (no metadata timestamp) and closes it."""
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None}, bbox_inches="tight")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def _figure(nrows: int, ncols: int, width: float = 10.0, height_per_row: float = 3.0, **kw: Any) -> tuple[Any, Any]:
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(nrows, ncols, figsize=(width, height_per_row * nrows + 0.6), squeeze=False, **kw)
    return fig, axes


class Series:
    """One curve: x, y, legend label, colour key or colour, line style."""

    def __init__(
        self,
        x: npt.ArrayLike,
        y: npt.ArrayLike,
        label: str,
        color: Optional[str] = None,
        style: str = "-",
        width: float = 1.5,
    ) -> None:
        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        self.label = label
        self.color = COLORS.get(color, color) if color else None
        self.style = style
        self.width = width


def panels(
    path: PathLike,
    title: str,
    grid: Sequence[Sequence[tuple[str, str, Sequence[Series]]]],
    *,
    width: float = 11.0,
    height_per_row: float = 2.8,
    sharex: bool = False,
    notes: Optional[Sequence[Sequence[str]]] = None,
) -> Path:
    """A grid of line plots. ``grid[row][col] = (panel title, y label, series)``; x is time [s]
    unless a series says otherwise through the panel's x label "xlabel|ylabel".

    ``notes[row][col]`` is an optional second title line of the panel (e.g. an MAE figure).
    """
    nrows = len(grid)
    ncols = max(len(r) for r in grid)
    with plt.rc_context(_STYLE):
        fig, axes = _figure(nrows, ncols, width, height_per_row, sharex=sharex)
        for i, row in enumerate(grid):
            for j in range(ncols):
                ax = axes[i][j]
                if j >= len(row):
                    ax.set_visible(False)
                    continue
                ptitle, ylabel, series = row[j]
                xlabel = "time t [s]"
                if "|" in ylabel:
                    xlabel, ylabel = ylabel.split("|", 1)
                for s in series:
                    ax.plot(s.x, s.y, s.style, color=s.color, label=s.label, linewidth=s.width)
                note = notes[i][j] if notes is not None and i < len(notes) and j < len(notes[i]) else ""
                ax.set_title(ptitle + (f"\n{note}" if note else ""), fontsize=10.5 if note else None)
                ax.set_ylabel(ylabel)
                if i == nrows - 1 or not sharex:
                    ax.set_xlabel(xlabel)
                if any(s.label for s in series):
                    ax.legend(loc="best")
        fig.suptitle(title, fontsize=12.5, fontweight="bold")
        fig.tight_layout()
        return save(fig, path)


def grouped_bars(
    path: PathLike,
    title: str,
    groups: Sequence[str],
    bars: Mapping[str, Sequence[float]],
    ylabel: str,
    *,
    seed: Optional[Mapping[str, Sequence[Optional[float]]]] = None,
    colors: Optional[Mapping[str, str]] = None,
    annotate: bool = True,
    group_notes: Optional[Sequence[str]] = None,
) -> Path:
    """Grouped bar chart in one panel; see :func:`bar_panels`. ``group_notes[k]`` is written above group k."""
    return bar_panels(path, title, [("", groups, bars, seed)], ylabel, colors=colors, annotate=annotate,
                      group_notes=[group_notes] if group_notes else None)


def bar_panels(
    path: PathLike,
    title: str,
    panels_: Sequence[tuple[str, Sequence[str], Mapping[str, Sequence[float]],
                            Optional[Mapping[str, Sequence[Optional[float]]]]]],
    ylabel: str,
    *,
    colors: Optional[Mapping[str, str]] = None,
    annotate: bool = True,
    group_notes: Optional[Sequence[Sequence[str]]] = None,
) -> Path:
    """Side-by-side grouped bar charts, one per panel = (title, groups, bars, seed).

    ``bars[name][k]`` is bar ``name`` of group ``k``; ``seed[name][k]`` (None to skip) is drawn as
    a black dash across that bar with a white diamond at its right edge. A panel whose values span more than a factor 100 uses a log scale.
    """
    n_panels = len(panels_)
    widths = [max(3.2, 0.9 * len(g) * max(len(b), 1) + 1.2) for _, g, b, _ in panels_]
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(1, n_panels, figsize=(sum(widths) + 0.5, 4.2), squeeze=False,
                                 gridspec_kw={"width_ratios": widths})
        for pi, (ax, (ptitle, groups, bars, seed)) in enumerate(zip(axes[0], panels_)):
            names = list(bars)
            n = len(names)
            x = np.arange(len(groups), dtype=float)
            w = 0.8 / max(n, 1)
            allv = [v for name in names for v in bars[name] if v is not None and np.isfinite(v) and v > 0]
            if seed:
                allv += [v for name in seed for v in seed[name] if v is not None and np.isfinite(v) and v > 0]
            log = bool(allv) and max(allv) / min(allv) > 100.0
            seed_drawn = False
            for k, name in enumerate(names):
                vals = np.asarray(bars[name], dtype=float)
                col = (colors or {}).get(name)
                col = COLORS.get(col, col) if col else _CYCLE[k % len(_CYCLE)]
                pos = x - 0.4 + w * (k + 0.5)
                rects = ax.bar(pos, vals, w * 0.92, label=name, color=col, alpha=0.9)
                if annotate:
                    for r, v in zip(rects, vals):
                        if np.isfinite(v):
                            ax.annotate(f"{v:.3g}", (r.get_x() + r.get_width() / 2, r.get_height()), ha="center",
                                        va="bottom", fontsize=7.5, xytext=(0, 1), textcoords="offset points",
                                        zorder=6, bbox={"boxstyle": "square,pad=0.05", "fc": "white", "ec": "none",
                                                        "alpha": 0.75})
                if seed and name in seed:
                    for p, sv in zip(pos, seed[name]):
                        if sv is not None and np.isfinite(sv):
                            # A dash across the bar at the seed's value, the diamond at the bar's right
                            # edge: clear of the value label centred on the bar's top.
                            ax.plot([p - 0.46 * w, p + 0.46 * w], [sv, sv], "-", color="black", linewidth=1.2, zorder=4)
                            ax.plot([p + 0.46 * w], [sv], "D", color="black", markersize=5.5, markerfacecolor="white",
                                    markeredgewidth=1.4, zorder=5, label=None if seed_drawn else "seed (paper)")
                            seed_drawn = True
            ax.set_xticks(x)
            ax.set_xticklabels(groups)
            ax.set_ylabel(ylabel + (" (log scale)" if log else ""))
            top = max(allv) if allv else 1.0
            if group_notes is not None and pi < len(group_notes):
                for gx, note in zip(x, group_notes[pi]):
                    if note:
                        ax.annotate(note, (gx, top * 1.12), ha="center", va="bottom", fontsize=8.5,
                                    fontweight="bold", color="#333")
            if log:
                ax.set_yscale("log")
                ax.set_ylim(top=top * 6.0)
            else:
                ax.set_ylim(0, top * 1.3)
            if ptitle:
                ax.set_title(ptitle)
            ax.legend(loc="upper center", ncol=3, fontsize=8)
        fig.suptitle(title, fontsize=12.5, fontweight="bold")
        fig.tight_layout()
        return save(fig, path)


def paths_xy(
    path: PathLike,
    title: str,
    series: Sequence[Series],
    *,
    points: Optional[Mapping[str, tuple[float, float]]] = None,
    reach: Optional[tuple[float, float]] = None,
    joint_series: Optional[Sequence[Series]] = None,
) -> Path:
    """Tool-point paths in the plane [mm] (left) and, optionally, joint-space paths [deg] (right).

    ``series`` x/y are in metres; ``joint_series`` x/y are θ1/θ2 in radians; ``reach`` =
    (r_min, r_max) [m] draws the workspace annulus.
    """
    ncols = 2 if joint_series else 1
    with plt.rc_context(_STYLE):
        fig, axes = _figure(1, ncols, width=5.2 * ncols + 0.6, height_per_row=4.6)
        ax = axes[0][0]
        if reach is not None:
            th = np.linspace(0, 2 * np.pi, 361)
            radii = [r for r in reach if r > 0]
            for k, r in enumerate(radii):
                lab = ("workspace limit, r = " + " / ".join(f"{1e3 * x:.0f}" for x in radii) + " mm") if k == 0 else None
                ax.plot(1e3 * r * np.cos(th), 1e3 * r * np.sin(th), ":", color="#999", linewidth=1.2, label=lab)
        for s in series:
            ax.plot(1e3 * s.x, 1e3 * s.y, s.style, color=s.color, label=s.label, linewidth=s.width)
        if points:
            for name, (px, py) in points.items():
                ax.plot([1e3 * px], [1e3 * py], "ko", markersize=5)
                ax.annotate(name, (1e3 * px, 1e3 * py), xytext=(5, 5), textcoords="offset points", fontweight="bold")
        ax.plot([0], [0], "k+", markersize=10)
        xs = np.concatenate([1e3 * s.x for s in series] + [np.array([0.0])])
        ys = np.concatenate([1e3 * s.y for s in series] + [np.array([0.0])])
        span = max(np.ptp(xs), np.ptp(ys), 1.0)
        cx, cy = 0.5 * (xs.min() + xs.max()), 0.5 * (ys.min() + ys.max())
        half = 0.5 * span * 1.15
        ax.set_xlim(cx - half, cx + half)
        ax.set_ylim(cy - half, cy + half)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title("tool-point path (base at +)")
        ax.legend(loc="best")
        if joint_series:
            ax2 = axes[0][1]
            for s in joint_series:
                ax2.plot(np.degrees(s.x), np.degrees(s.y), s.style, color=s.color, label=s.label, linewidth=s.width)
            ax2.set_xlabel("θ1 [deg]")
            ax2.set_ylabel("θ2 [deg]")
            ax2.set_title("joint-space path")
            ax2.legend(loc="best")
        fig.suptitle(title, fontsize=12.5, fontweight="bold")
        fig.tight_layout()
        return save(fig, path)


def bode(
    path: PathLike,
    title: str,
    curves: Sequence[tuple[str, npt.ArrayLike, npt.ArrayLike, npt.ArrayLike, str]],
    *,
    seed_freqs: Sequence[float] = (),
    margins: Optional[Mapping[str, tuple[float, float, float]]] = None,
    mag_lines: Sequence[tuple[float, str]] = (),
) -> Path:
    """Bode plot: ``curves`` = (label, f [Hz], magnitude [dB], phase [deg], colour key).

    ``seed_freqs`` [Hz] are drawn as dashed vertical lines (the seed's resonances);
    ``margins[label] = (crossover [Hz], phase margin [deg], phase there [deg])`` marks each curve's
    phase margin as a bar at that crossover (the one where the margin is smallest), from the curve to
    -180° (to +180° where the loop leads);
    ``mag_lines`` = (level [dB], label) horizontal reference lines.
    """
    with plt.rc_context(_STYLE):
        fig, axes = _figure(2, 1, width=10.0, height_per_row=3.1, sharex=True)
        am, ap = axes[0][0], axes[1][0]
        for label, f, mag, ph, col in curves:
            c = COLORS.get(col, col)
            am.semilogx(f, mag, color=c, label=label)
            ap.semilogx(f, ph, color=c, label=label)
            if margins and label in margins:
                fc, pm, phc = margins[label]
                if np.isfinite(fc) and np.isfinite(pm) and np.isfinite(phc):
                    # The bar spans from the curve at the crossing to the -1 point's phase: -180°
                    # where the loop lags (∠L <= 0), +180° where it leads.
                    ref = -180.0 if phc <= 0.0 else 180.0
                    am.plot([fc], [0.0], "o", color=c, markersize=5)
                    ap.plot([fc, fc], [ref, phc], "-", color=c, linewidth=3, alpha=0.6, solid_capstyle="butt")
                    ap.plot([fc], [phc], "o", color=c, markersize=4)
                    # Beside the bar's middle; a negative margin's below the bar's end, so that the
                    # labels of neighbouring short bars do not stack on one another.
                    at, va = ((fc, 0.5 * (ref + phc)), "center") if pm >= 0 else ((fc, phc), "top")
                    ap.annotate(f"PM {pm:.1f}° at {fc:.0f} Hz".replace("-", "−"), at, xytext=(7, -2 if pm < 0 else 0),
                                textcoords="offset points", ha="left", va=va, color=c, fontsize=8.5,
                                fontweight="bold", bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                                                         "alpha": 0.8})
        for k, fs in enumerate(seed_freqs):
            for a in (am, ap):
                a.axvline(fs, color="black", linestyle="--", linewidth=0.9, alpha=0.6,
                          label="seed resonance" if (k == 0 and a is am) else None)
            am.annotate(f"{fs:g} Hz", (fs, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12),
                        textcoords="offset points", fontsize=8, color="#333")
        for lvl, lab in mag_lines:
            am.axhline(lvl, color="#777", linestyle=":", linewidth=1)
            am.annotate(lab, (am.get_xlim()[0], lvl), xytext=(4, 2), textcoords="offset points", fontsize=7.5,
                        color="#555")
        am.axhline(0.0, color="#333", linewidth=0.8)
        ap.axhline(-180.0, color="#333", linewidth=0.8)
        am.set_ylabel("magnitude [dB]")
        ap.set_ylabel("phase [deg]")
        ap.set_xlabel("frequency f [Hz]")
        am.legend(loc="best")
        am.set_title(title, fontweight="bold")
        fig.tight_layout()
        return save(fig, path)


def sweep(
    path: PathLike,
    title: str,
    panels_: Sequence[tuple[str, str, Sequence[tuple[str, npt.ArrayLike, npt.ArrayLike, str]],
                            Sequence[tuple[str, npt.ArrayLike, npt.ArrayLike, str]]]],
    xlabel: str,
) -> Path:
    """Side-by-side line+marker plots of a quantity against a parameter.

    Each panel: (title, y label, curves (label, x, y, colour), seed points (label, x, y, colour)).
    """
    n = len(panels_)
    with plt.rc_context(_STYLE):
        fig, axes = _figure(1, n, width=4.2 * n + 0.8, height_per_row=3.6)
        for k, (ptitle, ylabel, curves, seeds) in enumerate(panels_):
            ax = axes[0][k]
            for label, x, y, col in curves:
                ax.plot(x, y, "o-", color=COLORS.get(col, col), label=label)
            for label, x, y, col in seeds:
                ax.plot(x, y, "D", color=COLORS.get(col, col), markerfacecolor="white", markeredgewidth=1.8,
                        markersize=7, label=label, linestyle="none")
            ax.set_title(ptitle)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.set_ylim(bottom=0)
            ax.legend(loc="best")
        fig.suptitle(title, fontsize=12.5, fontweight="bold")
        fig.tight_layout()
        return save(fig, path)
