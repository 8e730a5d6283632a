"""Former home of ``ddscara plan``, ``simulate``, ``bode`` and ``tune-filters``: they live in
:mod:`ddscara.cli` now, one module per command. These names stay importable from here for one
release."""
from __future__ import annotations

from .cli.bode import run as bode
from .cli.plan import check_plan_sizes, current_stats, limit_excess, pvt_table, scurve_min_tm, time_grid
from .cli.plan import run as plan
from .cli.simulate import TRAJ_COLUMNS, read_trajectory_csv, trajectory_from_samples
from .cli.simulate import run as simulate
from .cli.tune_filters import parse_grid
from .cli.tune_filters import run as tune_filters

__all__ = ["TRAJ_COLUMNS", "bode", "check_plan_sizes", "current_stats", "limit_excess", "parse_grid", "plan",
           "pvt_table", "read_trajectory_csv", "scurve_min_tm", "simulate", "time_grid", "trajectory_from_samples",
           "tune_filters"]
