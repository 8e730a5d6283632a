"""Servo and plant configuration files (TOML): the command line's entry points to the C++ reader and writer.

The files are read and written in C++ (``ddscara::io``: ``ServoConfig.load`` / ``from_toml`` /
``to_toml``, the same for ``PlantConfig``), from one list of fields per structure
(``include/ddscara/io/servo_fields.hpp``, ``plant_fields.hpp``) that pickling uses too. A file holds
*changes to the paper defaults for the robot*: the loader starts from
``ServoConfig.paper_default(robot)`` / ``PlantConfig.paper_default(robot)`` and applies every key of
the file (nested tables for nested structures, arrays of tables for per-axis / per-joint lists).
Unknown keys, wrongly typed values and (servo files) out-of-range values are :class:`ConfigFileError`
naming the file, the key path, the value and the limit; plant values are range-checked when the
plant is built (``ConfigError``).

:func:`config_toml` / :func:`dump_config` write every field (a complete file with units in comments
that loads back to the same configuration); the example files under ``data/`` were produced this way.
"""
from __future__ import annotations

import tomllib  # Python >= 3.11 (pyproject's requires-python)
from pathlib import Path
from typing import Any, Optional, Union

from . import _ddscara as _dd
from ._ddscara import ConfigFileError
from .io import PathLike, atomic_write_text

__all__ = ["ConfigFileError", "config_toml", "dump_config", "load_plant", "load_servo", "read_toml", "to_dict"]

#: A configuration that has a file form.
FileConfig = Union["_dd.ServoConfig", "_dd.PlantConfig"]


def load_servo(robot: "_dd.Robot", path: Optional[PathLike] = None) -> "_dd.ServoConfig":
    """``ServoConfig.paper_default(robot)`` with the file's values applied (None: the defaults)."""
    base = _dd.ServoConfig.paper_default(robot)
    return base if path is None else _dd.ServoConfig.load(str(path), base)


def load_plant(robot: "_dd.Robot", path: Optional[PathLike] = None) -> "_dd.PlantConfig":
    """``PlantConfig.paper_default(robot)`` with the file's values applied (None: the defaults)."""
    base = _dd.PlantConfig.paper_default(robot)
    return base if path is None else _dd.PlantConfig.load(str(path), base)


def config_toml(cfg: FileConfig, header: str = "") -> str:
    """Every field of a servo or plant configuration as commented TOML text (``cfg.to_toml``)."""
    return str(cfg.to_toml(header))


def dump_config(cfg: FileConfig, path: PathLike, header: str = "") -> Path:
    """Writes every field of a servo or plant configuration as TOML, atomically."""
    return atomic_write_text(path, config_toml(cfg, header))


def to_dict(cfg: FileConfig) -> dict[str, Any]:
    """Every field of a servo or plant configuration, nested as in its file (the parsed ``to_toml``)."""
    return tomllib.loads(config_toml(cfg))


def read_toml(path: PathLike) -> dict[str, Any]:
    """Parses a TOML file of another kind (e.g. a sweep file); errors name the file and the line."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise ConfigFileError(f"{p}: cannot read ({e.strerror})") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigFileError(f"{p}: {e}") from None
