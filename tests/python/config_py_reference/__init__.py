"""The Python configuration loader/writer as it was before the files moved to C++ (a test oracle)."""
from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType


def legacy_config() -> ModuleType:
    """``legacy_config.py`` loaded as ``ddscara.legacy_config`` (so its relative imports resolve)."""
    spec = importlib.util.spec_from_file_location("ddscara.legacy_config", Path(__file__).with_name("legacy_config.py"))
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
