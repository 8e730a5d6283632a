"""``ddscara sweep CONFIG.toml``: a design sweep described in a file (format in docs/batch.md).

Reads the sweep file, runs :func:`ddscara.batch.sweep` serially, on a LocalCluster of worker
processes (``--workers N``) or on a running Dask scheduler (``--scheduler ADDRESS``), and writes
into ``--out``: ``sweep.csv`` (one row per case), ``sweep.parquet`` (when pyarrow is installed),
``task_loss.csv`` (the loss of the whole task per variant and tm), ``loss_vs_tm.png`` and
``best_variant.png``. Exit status 0 when every case planned, 1 when some failed (the table says
which and why), 2 for a bad file or option, 3 when dask/pandas are missing.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Optional

import numpy as np

from .common import EXIT_FAILED, EXIT_OK, MissingComponent, UserError, extension, out_print, pos_int

if TYPE_CHECKING:
    import pandas as pd


#: Keys of the top level of a sweep file.
TOP_KEYS = ("robot", "tm", "task", "moves", "variants", "planner", "simulate", "chunk_size")
#: Most motion times, moves and variants a sweep file may list (each multiplies the case count).
MAX_LIST = 1000


class SweepFileError(ValueError):
    """A sweep file is malformed; the message names the file and the key."""


def _number_list(v: object, src: str, key: str, positive: bool = False) -> list[float]:
    vals = v if isinstance(v, list) else [v]
    out = []
    for k, x in enumerate(vals):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise SweepFileError(f"{src}: {key}[{k}] = {x!r} is invalid: must be a finite number")
        if positive and x <= 0:
            raise SweepFileError(f"{src}: {key}[{k}] = {x!r} is invalid: must be > 0")
        out.append(float(x))
    if not out:
        raise SweepFileError(f"{src}: {key}: empty list")
    if len(out) > MAX_LIST:
        raise SweepFileError(f"{src}: {key} has {len(out)} entries: must be <= {MAX_LIST}")
    return out


def _angles(v: object, src: str, key: str) -> np.ndarray:
    """Two joint angles [rad] (files are in SI units, docs/config.md)."""
    vals = _number_list(v, src, key)
    if len(vals) != 2:
        raise SweepFileError(f"{src}: {key} has {len(vals)} values: expected 2 joint angles [rad]")
    return np.asarray(vals)


class SweepSpec:
    """A parsed sweep file: robot, variants, moves [rad], motion times [s], planner options."""

    def __init__(self, path: Path) -> None:
        from .. import batch  # noqa: PLC0415
        from ..config import ConfigFileError, read_toml  # noqa: PLC0415

        dd = extension()
        src = str(path)
        try:
            data = read_toml(path)
        except ConfigFileError as e:
            raise SweepFileError(str(e)) from None
        unknown = sorted(set(data) - set(TOP_KEYS))
        if unknown:
            raise SweepFileError(f"{src}: {unknown[0]}: unknown key (expected one of {', '.join(TOP_KEYS)})")
        # robot
        if "robot" in data:
            rpath = Path(str(data["robot"]))
            if not rpath.is_absolute():
                rpath = path.parent / rpath
            if not rpath.is_file():
                raise SweepFileError(f"{src}: robot = {data['robot']!r}: no such file ({rpath})")
            self.robot = dd.Robot.load(str(rpath))
            self.robot_label = rpath.name
        else:
            self.robot = dd.Robot.paper_ddscara()
            self.robot_label = "the paper arm (Robot.paper_ddscara)"
        # motion times
        if "tm" not in data:
            raise SweepFileError(f"{src}: tm: missing (the motion times [s], e.g. tm = [0.3, 0.4, 0.5])")
        self.tms = _number_list(data["tm"], src, "tm", positive=True)
        # moves
        task = data.get("task")
        if task is not None and "moves" in data:
            raise SweepFileError(f"{src}: give either task or [[moves]], not both")
        self.moves: list[tuple[np.ndarray, np.ndarray]] = []
        self.move_names: list[str] = []
        if task is not None:
            if task != "square":
                raise SweepFileError(f"{src}: task = {task!r} is invalid: must be \"square\" (Fig. 15)")
            self.moves = batch.square_moves(self.robot)
            self.move_names = ["A->B", "B->C", "C->D", "D->A"]
        elif "moves" in data:
            moves = data["moves"]
            if not isinstance(moves, list) or not all(isinstance(m, dict) for m in moves):
                raise SweepFileError(f"{src}: moves: expected [[moves]] tables with from = [θ1, θ2], to = [θ1, θ2] [rad]")
            if len(moves) > MAX_LIST:
                raise SweepFileError(f"{src}: moves has {len(moves)} entries: must be <= {MAX_LIST}")
            for k, m in enumerate(moves):
                bad = sorted(set(m) - {"from", "to", "name"})
                if bad:
                    raise SweepFileError(f"{src}: moves[{k}].{bad[0]}: unknown key (expected from, to, name)")
                for need in ("from", "to"):
                    if need not in m:
                        raise SweepFileError(f"{src}: moves[{k}].{need}: missing (joint angles [rad])")
                self.moves.append((_angles(m["from"], src, f"moves[{k}].from"),
                                   _angles(m["to"], src, f"moves[{k}].to")))
                self.move_names.append(str(m.get("name", f"move {k}")))
        else:
            raise SweepFileError(f"{src}: no moves: set task = \"square\" or give [[moves]] tables")
        # variants
        variants = data.get("variants", [{"name": "base"}])
        if not isinstance(variants, list) or not all(isinstance(v, dict) for v in variants):
            raise SweepFileError(f"{src}: variants: expected [[variants]] tables (name and parameters)")
        if len(variants) > MAX_LIST:
            raise SweepFileError(f"{src}: variants has {len(variants)} entries: must be <= {MAX_LIST}")
        self.variants: list[dict[str, Any]] = []
        for k, v in enumerate(variants):
            try:
                batch._variant_values(v, f"variants[{k}]")  # noqa: SLF001 - the same check as sweep()
                batch.apply_variant(self.robot, v)
            except ValueError as e:
                raise SweepFileError(f"{src}: {e}" if str(e).startswith("variants[") else
                                     f"{src}: variants[{k}] ({v.get('name', k)}): {e}") from None
            self.variants.append(dict(v, name=str(v.get("name", f"variant {k}"))))
        names = [v["name"] for v in self.variants]
        if len(set(names)) != len(names):
            raise SweepFileError(f"{src}: variants: names must be distinct (got {names})")
        # planner options
        self.options = dd.PlanOptions()
        planner = data.get("planner", {})
        if not isinstance(planner, dict):
            raise SweepFileError(f"{src}: planner: expected a [planner] table of PlanOptions fields")
        for key, value in planner.items():
            if key.startswith("_") or not hasattr(self.options, key) or callable(getattr(self.options, key)):
                raise SweepFileError(f"{src}: planner.{key}: unknown PlanOptions field (docs/planner.md)")
            cur = getattr(self.options, key)
            if isinstance(cur, bool) != isinstance(value, bool) or (isinstance(cur, (int, float)) and isinstance(value, str)):
                raise SweepFileError(f"{src}: planner.{key} = {value!r} is invalid: expected {type(cur).__name__}")
            try:
                setattr(self.options, key, value)
            except TypeError:
                raise SweepFileError(f"{src}: planner.{key} = {value!r} is invalid: expected "
                                     f"{type(cur).__name__}") from None
        try:
            self.options.validate()
        except ValueError as e:
            raise SweepFileError(f"{src}: planner: {e}") from None
        self.simulate = data.get("simulate", False)
        if not isinstance(self.simulate, bool):
            raise SweepFileError(f"{src}: simulate = {self.simulate!r} is invalid: expected true or false")
        cs = data.get("chunk_size", 0)
        if isinstance(cs, bool) or not isinstance(cs, int) or cs < 0:
            raise SweepFileError(f"{src}: chunk_size = {cs!r} is invalid: must be an integer >= 0 (0 = automatic)")
        self.chunk_size: Optional[int] = cs or None

    @property
    def n_cases(self) -> int:
        return len(self.variants) * len(self.moves) * len(self.tms)


def register(add: Callable[..., argparse.ArgumentParser]) -> None:
    """Adds the ``sweep`` sub-command through ``add(name, help, description, examples)``."""
    sw = add("sweep", "design sweep: robot variants x moves x tm, serial or on Dask workers",
             """
             Plans every case of a sweep file (robot variants x moves x motion times; format in
             docs/batch.md) and writes into --out: sweep.csv (one row per case: parameters, status,
             copper loss, peak currents), sweep.parquet (with pyarrow), task_loss.csv, loss_vs_tm.png
             and best_variant.png, and prints the task loss per variant and tm. Runs in this process,
             on a LocalCluster of N worker processes (--workers) or on a running Dask scheduler
             (--scheduler); needs `pip install 'ddscara[dask]'` (pandas; dask for the cluster).
             Exit status 1 if some cases failed (the table says which and why).
             """,
             ["ddscara sweep docs/examples/motor_sizing.toml --workers 2 --out sizing/",
              "ddscara sweep sweep.toml --scheduler tcp://10.0.0.5:8786 --out big_sweep/"])
    sw.add_argument("config", metavar="CONFIG.toml", help="sweep file (docs/batch.md)")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="address of a running Dask scheduler")
    where.add_argument("--workers", type=pos_int, metavar="N",
                       help="start a LocalCluster of N worker processes (one thread each)")
    sw.add_argument("--out", metavar="DIR", default="sweep_out", help="output directory (default sweep_out)")
    sw.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    sw.set_defaults(func=run)


def task_losses(df: pd.DataFrame) -> pd.DataFrame:
    """Loss of the whole task (Σ over moves) per variant and tm [J]; NaN where any move failed."""
    g = df.groupby(["variant_index", "variant", "tm_s"], sort=True)
    out = g.agg(task_loss_J=("loss_J", "sum"), moves_ok=("ok", "sum"), moves=("ok", "size")).reset_index()
    out.loc[out["moves_ok"] < out["moves"], "task_loss_J"] = math.nan
    return out


def best_variants(df: pd.DataFrame) -> pd.DataFrame:
    """Per move and tm: the variant of least loss among the cases that planned, and its loss."""
    ok = df[df["ok"]]
    if ok.empty:
        return ok.assign(best_variant=[])[["move", "tm_s"]]
    idx = ok.groupby(["move", "tm_s"])["loss_J"].idxmin()
    return ok.loc[idx, ["move", "tm_s", "variant", "loss_J"]].rename(columns={"variant": "best_variant"}) \
        .reset_index(drop=True)


def plot_loss_vs_tm(tl: pd.DataFrame, path: Path) -> Path:
    from .. import plotting  # noqa: PLC0415

    plt = plotting.plt
    with plt.rc_context(plotting._STYLE):  # noqa: SLF001 - the package's figure style
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for (vi, name), g in tl.groupby(["variant_index", "variant"], sort=True):
            ax.plot(g["tm_s"], g["task_loss_J"], "o-", label=str(name))
        ax.set_xlabel("motion time tm [s]")
        ax.set_ylabel("copper loss of the task, eq. (29) [J]")
        ax.set_yscale("log")
        ax.set_title("Task copper loss vs motion time per variant")
        ax.legend(loc="best")
        fig.tight_layout()
        return plotting.save(fig, path)


def plot_best_variant(df: pd.DataFrame, move_names: list[str], path: Path) -> Path:
    """Loss per move and variant (grouped bars) at each tm; the least per move is outlined."""
    from .. import plotting  # noqa: PLC0415

    plt = plotting.plt
    tms = sorted(df["tm_s"].unique())
    variants = list(dict.fromkeys(df.sort_values("variant_index")["variant"]))
    moves = sorted(df["move"].unique())
    with plt.rc_context(plotting._STYLE):  # noqa: SLF001
        fig, axes = plt.subplots(1, len(tms), figsize=(3.6 * len(tms) + 1.0, 3.8), squeeze=False)
        width = 0.8 / max(len(variants), 1)
        for a, tm in enumerate(tms):
            ax = axes[0][a]
            sub = df[df["tm_s"] == tm]
            for k, v in enumerate(variants):
                ys = [float(sub[(sub["move"] == m) & (sub["variant"] == v)]["loss_J"].iloc[0])
                      if not sub[(sub["move"] == m) & (sub["variant"] == v)].empty else math.nan for m in moves]
                bars = ax.bar(np.arange(len(moves)) + (k - (len(variants) - 1) / 2) * width, ys, width,
                              color=f"C{k}")
                for m, bar in zip(moves, bars):
                    ok = sub[(sub["move"] == m) & sub["ok"]]
                    if not ok.empty and ok.loc[ok["loss_J"].idxmin(), "variant"] == v:
                        bar.set_edgecolor("black")
                        bar.set_linewidth(2.0)
            ax.set_xticks(np.arange(len(moves)))
            ax.set_xticklabels([move_names[m] if m < len(move_names) else str(m) for m in moves], fontsize=8)
            ax.set_title(f"tm = {tm:g} s")
            ax.set_ylabel("copper loss [J]" if a == 0 else "")
        from matplotlib.patches import Patch  # noqa: PLC0415

        fig.legend(handles=[Patch(facecolor=f"C{k}", label=str(v)) for k, v in enumerate(variants)],
                   loc="upper right", fontsize=8)
        fig.suptitle("Loss per move and variant (best variant outlined)")
        fig.tight_layout(rect=(0, 0, 0.85, 1))
        return plotting.save(fig, path)


def run(args: argparse.Namespace) -> int:
    """The body of ``ddscara sweep``; returns the exit status."""
    from .. import batch  # noqa: PLC0415

    path = Path(args.config)
    if not path.is_file():
        raise UserError(f"CONFIG: no such file: {path}")
    try:
        batch._require("pandas", "ddscara sweep")  # noqa: SLF001
        if args.scheduler or args.workers:
            batch._require("dask.distributed", "ddscara sweep --scheduler/--workers")  # noqa: SLF001
    except batch.MissingDependencyError as e:
        raise MissingComponent(str(e)) from None
    try:
        spec = SweepSpec(path)
    except SweepFileError as e:
        raise UserError(str(e)) from None
    out = Path(args.out)
    client = None
    t_start = time.perf_counter()
    try:
        if args.scheduler:
            import dask.distributed as distributed  # noqa: PLC0415

            client = distributed.Client(args.scheduler)
            where = f"the Dask scheduler at {args.scheduler} ({batch._n_workers(client)} workers)"  # noqa: SLF001
        elif args.workers:
            client = batch.local_client(args.workers)
            where = f"a LocalCluster of {args.workers} worker processes"
        else:
            where = "this process (serial)"
        if not args.quiet:
            print(f"ddscara sweep: {spec.n_cases} cases ({len(spec.variants)} variants x {len(spec.moves)} moves x "
                  f"{len(spec.tms)} tm) of {spec.robot_label} on {where}", file=sys.stderr)
        t0 = time.perf_counter()
        df = batch.sweep(spec.robot, spec.variants, spec.moves, spec.tms, client=client, options=spec.options,
                         simulate=spec.simulate, chunk_size=spec.chunk_size, progress=not args.quiet)
        elapsed = time.perf_counter() - t0
    finally:
        if client is not None:
            cluster = client.cluster if args.workers else None
            client.close()
            if cluster is not None:
                cluster.close()
    df.insert(df.columns.get_loc("move") + 1, "move_name", [spec.move_names[m] for m in df["move"]])
    out.mkdir(parents=True, exist_ok=True)
    written = [batch.write_table(df, out / "sweep.csv")]
    try:
        written.append(batch.write_table(df, out / "sweep.parquet"))
    except batch.MissingDependencyError:
        pass  # pyarrow is optional; the CSV has the same table
    tl = task_losses(df)
    written.append(batch.write_table(tl, out / "task_loss.csv"))
    written.append(str(plot_loss_vs_tm(tl, out / "loss_vs_tm.png")))
    written.append(str(plot_best_variant(df, spec.move_names, out / "best_variant.png")))
    failed = int((~df["ok"]).sum())
    if not args.quiet:
        out_print(f"{spec.n_cases} cases in {elapsed:.1f} s ({time.perf_counter() - t_start:.1f} s with start-up); "
                  f"{spec.n_cases - failed} planned, {failed} failed")
        out_print("task copper loss [J] (Σ over moves; - = a move failed):")
        piv = tl.pivot(index="variant", columns="tm_s", values="task_loss_J")
        piv = piv.loc[list(dict.fromkeys(tl.sort_values("variant_index")["variant"]))]
        out_print("  " + "variant".ljust(24) + "".join(f"tm={t:g} s".rjust(12) for t in piv.columns))
        for name, row in piv.iterrows():
            out_print("  " + str(name)[:24].ljust(24) + "".join(
                (f"{x:12.4g}" if math.isfinite(x) else "-".rjust(12)) for x in row.values))
        best = tl.dropna().loc[lambda d: d.groupby("tm_s")["task_loss_J"].idxmin()] if tl["task_loss_J"].notna().any() \
            else tl.iloc[0:0]
        for _, r in best.iterrows():
            out_print(f"  best at tm = {r['tm_s']:g} s: {r['variant']} ({r['task_loss_J']:.4g} J)")
        out_print("wrote " + ", ".join(written))
    if failed:
        for _, r in df[~df["ok"]].head(5).iterrows():
            print(f"ddscara sweep: case {r['variant']} / {r['move_name']} / tm = {r['tm_s']:g} s: {r['status']}: "
                  f"{str(r['message'])[:200]}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
