"""Former home of ``ddscara sweep``: it lives in :mod:`ddscara.cli.sweep` now. These names stay
importable from here for one release."""
from __future__ import annotations

from .cli.sweep import (MAX_LIST, TOP_KEYS, SweepFileError, SweepSpec, best_variants, plot_best_variant,
                        plot_loss_vs_tm, run, task_losses)

__all__ = ["MAX_LIST", "TOP_KEYS", "SweepFileError", "SweepSpec", "best_variants", "plot_best_variant",
           "plot_loss_vs_tm", "run", "task_losses"]
