"""Servo and plant configuration files (TOML) on top of the bound configuration objects.

A servo or plant file is read as *changes to the paper defaults for the robot*: the loader starts
from ``ServoConfig.paper_default(robot)`` / ``PlantConfig.paper_default(robot)`` and applies every
key of the file to the field of the same name (nested tables for nested structures, arrays of
tables for per-axis / per-joint lists). Unknown keys and wrongly typed values are errors naming the
file and the key path; the values themselves are validated by the C++ configuration checks
(``ConfigError`` naming the field, the value and the limit) when the servo or plant is built.

``dump_servo`` / ``dump_plant`` write every field (a complete, commented-free file that loads back
to the same configuration); the example files under ``data/`` were produced this way.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

from .io import PathLike, atomic_write_text

import tomllib  # Python >= 3.11 (pyproject's requires-python)


class ConfigFileError(ValueError):
    """A configuration file could not be read or does not match the configuration structure."""


_SKIP = {"paper_default", "rigid", "validate"}


def public_fields(obj: Any) -> list[str]:
    """Names of the data attributes of a bound configuration object (no methods, no dunders)."""
    names = []
    for n in dir(obj):
        if n.startswith("_") or n in _SKIP:
            continue
        try:
            v = getattr(obj, n)
        except Exception:  # noqa: BLE001 - a property that cannot be read is not a field
            continue
        if callable(v) and not _is_struct(v):
            continue
        names.append(n)
    return sorted(names)


def _is_scalar(v: Any) -> bool:
    return isinstance(v, (bool, int, float, str, np.integer, np.floating, np.bool_))


def _is_struct(v: Any) -> bool:
    """A bound C++ struct: not a scalar, list, array or enum, and has public fields."""
    if _is_scalar(v) or isinstance(v, (list, tuple, dict, np.ndarray)) or v is None:
        return False
    if hasattr(v, "__members__") or hasattr(type(v), "__members__"):  # pybind11 enum
        return False
    return type(v).__module__.startswith("ddscara")


def to_dict(obj: Any) -> dict[str, Any]:
    """Every field of a bound configuration object, recursively, as TOML-ready values."""
    out: dict[str, Any] = {}
    for n in public_fields(obj):
        v = _plain(getattr(obj, n))
        if v is not None:
            out[n] = v
    return out


def _is_schedule(v: Any) -> bool:
    return type(v).__name__ == "PostureSchedule"


def schedule_to_dict(sch: Any) -> dict[str, Any]:
    """A posture schedule as {mode, knots = [[θ2 [rad], ωz [rad/s], ξz, ωp [rad/s], ξp], ...]}."""
    mode = str(getattr(sch.mode, "name", sch.mode))
    return {"mode": mode, "knots": [[float(x) for x in row] for row in np.asarray(sch.knots, dtype=float)]}


def schedule_from_dict(value: Any, source: str, path: str) -> Any:
    """Builds a PostureSchedule from {mode = "Constant" | "Pchip", knots = [[θ2, ωz, ξz, ωp, ξp], ...]}."""
    dd = _dd()
    if not isinstance(value, dict):
        raise ConfigFileError(f"{source}: {path}: expected a table with mode and knots")
    unknown = set(value) - {"mode", "knots"}
    if unknown:
        raise ConfigFileError(f"{source}: {path}.{sorted(unknown)[0]}: unknown key (expected mode, knots)")
    mode = value.get("mode", "Pchip")
    try:
        knots = np.asarray(value.get("knots", []), dtype=float)
    except (TypeError, ValueError):
        raise ConfigFileError(f"{source}: {path}.knots: expected rows of 5 numbers") from None
    if knots.ndim != 2 or knots.shape[1] != 5 or len(knots) < 1:
        raise ConfigFileError(f"{source}: {path}.knots: expected rows [theta2, wz, xz, wp, xp] (rad, rad/s, -, rad/s, -)")
    if not np.all(np.isfinite(knots)):
        raise ConfigFileError(f"{source}: {path}.knots: values must be finite")
    if mode == "Constant":
        _, wz, xz, wp, xp = knots[0]
        bp = dd.BiquadParams()
        bp.wz, bp.xz, bp.wp, bp.xp = wz, xz, wp, xp
        return dd.PostureSchedule.constant(bp)
    if mode == "Pchip":
        try:
            return dd.PostureSchedule.pchip(knots)
        except ValueError as e:
            raise ConfigFileError(f"{source}: {path}: {e}") from None
    raise ConfigFileError(f"{source}: {path}.mode = {mode!r} is invalid: expected \"Constant\" or \"Pchip\"")


def _plain(v: Any) -> Any:
    if _is_schedule(v):
        return schedule_to_dict(v)
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, str):
        return v
    if hasattr(type(v), "__members__"):
        return str(getattr(v, "name", v))
    if isinstance(v, np.ndarray):
        return [_plain(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if _is_struct(v):
        return to_dict(v)
    return None


def apply_dict(obj: Any, data: Mapping[str, Any], source: str, prefix: str = "") -> Any:
    """Applies ``data`` to ``obj`` field by field; returns ``obj``. Raises ConfigFileError."""
    known = set(public_fields(obj))
    for key, value in data.items():
        path = f"{prefix}{key}"
        if key not in known:
            raise ConfigFileError(f"{source}: {path}: unknown key (expected one of {', '.join(sorted(known))})")
        cur = getattr(obj, key)
        new = _convert(cur, value, source, path)
        try:
            setattr(obj, key, new)
        except AttributeError:
            # Read-only sequences of live references (ServoConfig.axes, FilterBankConfig.slots,
            # PlantConfig.joints) were updated in place by _convert; they have a fixed length, so
            # entries beyond it would be dropped silently.
            if not (isinstance(cur, (tuple, list)) and cur and _is_struct(cur[0])):
                raise ConfigFileError(f"{source}: {path}: this field cannot be set from a file") from None
            if len(new) > len(cur):
                raise ConfigFileError(f"{source}: {path}: at most {len(cur)} entries, got {len(new)}") from None
        except TypeError as e:
            raise ConfigFileError(f"{source}: {path} = {value!r} is invalid: {e}") from None
    return obj


def _convert(cur: Any, value: Any, source: str, path: str) -> Any:
    if _is_schedule(cur):
        return schedule_from_dict(value, source, path)
    if isinstance(cur, (bool, np.bool_)):
        if not isinstance(value, bool):
            raise ConfigFileError(f"{source}: {path} = {value!r} is invalid: expected true or false")
        return value
    if isinstance(cur, (int, np.integer)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigFileError(f"{source}: {path} = {value!r} is invalid: expected an integer")
        return value
    if isinstance(cur, (float, np.floating)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigFileError(f"{source}: {path} = {value!r} is invalid: expected a number "
                                  "(units are fixed, see docs/config.md; do not write them into values)")
        if not math.isfinite(float(value)):
            raise ConfigFileError(f"{source}: {path} = {value!r} is invalid: must be finite")
        return float(value)
    if isinstance(cur, str):
        if not isinstance(value, str):
            raise ConfigFileError(f"{source}: {path} = {value!r} is invalid: expected a string")
        return value
    if hasattr(type(cur), "__members__"):  # enum by name
        members = type(cur).__members__
        if not isinstance(value, str) or value not in members:
            raise ConfigFileError(f"{source}: {path} = {value!r} is invalid: expected one of {', '.join(members)}")
        return members[value]
    if isinstance(cur, np.ndarray):
        n_want = cur.shape[0] if cur.ndim else 1
        try:
            if not isinstance(value, list) or any(isinstance(x, (bool, str)) for x in value):
                raise TypeError
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigFileError(f"{source}: {path} = {value!r} is invalid: expected {n_want} numbers") from None
        if not np.all(np.isfinite(arr)):
            raise ConfigFileError(f"{source}: {path} = {value!r} is invalid: values must be finite")
        if arr.shape != cur.shape:
            raise ConfigFileError(f"{source}: {path}: expected {cur.shape[0] if cur.ndim else 1} numbers")
        return arr
    if isinstance(cur, (list, tuple)):
        if not isinstance(value, list):
            raise ConfigFileError(f"{source}: {path}: expected an array")
        items = list(cur)
        if items and _is_struct(items[0]):
            # Arrays of tables: entries update the existing elements; more entries extend the list
            # with copies of the last element's type (e.g. more schedule knots).
            if isinstance(cur, tuple) and len(value) > len(items):
                raise ConfigFileError(f"{source}: {path}: at most {len(items)} entries, got {len(value)}")
            out = []
            for k, v in enumerate(value):
                if not isinstance(v, dict):
                    raise ConfigFileError(f"{source}: {path}[{k}]: expected a table")
                base = items[k] if k < len(items) else type(items[-1])()
                out.append(apply_dict(base, v, source, f"{path}[{k}]."))
            return out if not isinstance(cur, tuple) else tuple(out) + tuple(items[len(out):])
        if items and len(value) != len(items) and isinstance(cur, tuple):
            raise ConfigFileError(f"{source}: {path}: expected exactly {len(items)} values")
        return [(_convert(items[min(k, len(items) - 1)], v, source, f"{path}[{k}]") if items else v)
                for k, v in enumerate(value)]
    if _is_struct(cur):
        if not isinstance(value, dict):
            raise ConfigFileError(f"{source}: {path}: expected a table [{path}]")
        return apply_dict(cur, value, source, f"{path}.")
    raise ConfigFileError(f"{source}: {path}: this field cannot be set from a file")


def read_toml(path: PathLike) -> dict[str, Any]:
    """Parses a TOML file; errors name the file and the line."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise ConfigFileError(f"{p}: cannot read ({e.strerror})") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigFileError(f"{p}: {e}") from None


# ----------------------------------------------------------------------------- TOML writer
def _toml_key(k: str) -> str:
    return k if all(c.isalnum() or c in "_-" for c in k) else '"' + k.replace('"', '\\"') + '"'


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if math.isnan(v):
            return "nan"
        r = repr(v)
        return r if ("." in r or "e" in r or "n" in r) else r + ".0"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        if v and all(isinstance(x, list) for x in v):  # rows of a table: one per line
            return "[\n" + "".join(f"  {_toml_value(x)},\n" for x in v) + "]"
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


#: Comments of the written files where the binding's docstring speaks of the Python objects
#: (live references, tuples, assigning copies back) instead of the file's tables.
FILE_COMMENTS: dict[str, str] = {
    "axes": "one table per axis, in order: axis 0 (shoulder), axis 1 (elbow)",
    "joints": "one table per joint, in order: axis 0 (shoulder), axis 1 (elbow)",
    "filters": "the axis's filter bank: the slots below run in series (eq. 24)",
    "slots": "one table per filter slot, in the order they run; enabled = false skips a slot",
    "schedule": "posture schedule of the filter parameters over θ2",
    "current_input": "\"QAxis\" (the q-axis current) or \"PhaseCurrents\" (two phase currents, Park transform)",
}

#: Phrases of binding docstrings that describe the Python API, never a file.
_API_PHRASES = re.compile(r"live reference|assign (?:the|a new)|a copy|tuple of|\(self|returns? ", re.I)


def file_comment(name: str, doc: str) -> str:
    """The comment written beside field ``name`` in a TOML file: the binding's one-line docstring,
    unless it describes the Python API (then :data:`FILE_COMMENTS`, or none)."""
    if name in FILE_COMMENTS:
        return FILE_COMMENTS[name]
    if _API_PHRASES.search(doc):
        return ""
    # Python spellings to the file's: booleans as TOML writes them, numpy shapes as words.
    doc = re.sub(r"\bFalse\b", "false", re.sub(r"\bTrue\b", "true", doc))
    return re.sub(r",?\s*\(2,\)", ", one value per axis", doc)


def field_docs(obj: Any) -> dict[str, Any]:
    """Comments for the fields of a bound configuration in a written file (nested like
    :func:`to_dict`): the bindings' docstrings as :func:`file_comment` filters them."""
    out: dict[str, Any] = {}
    for n in public_fields(obj):
        v = getattr(obj, n)
        desc = getattr(type(obj), n, None)
        doc = (getattr(desc, "__doc__", None) or "").strip().splitlines()
        doc_s = file_comment(n, doc[0] if doc and not doc[0].startswith(("(self", n + "(")) else "")
        if _is_schedule(v):
            out[n] = {"__doc__": doc_s or "posture schedule of the filter parameters over θ2",
                      "mode": "\"Constant\" (first knot's parameters everywhere) or \"Pchip\" (monotone cubic in θ2)",
                      "knots": "rows: theta2 [rad], wz [rad/s], xz [-], wp [rad/s], xp [-] (eq. 24)"}
        elif _is_struct(v):
            out[n] = {"__doc__": doc_s, **field_docs(v)}
        elif isinstance(v, (list, tuple)) and v and _is_struct(v[0]):
            out[n] = {"__doc__": doc_s, **field_docs(v[0])}
        else:
            out[n] = doc_s
    return out


def dumps_toml(data: Mapping[str, Any], header: str = "", docs: Optional[Mapping[str, Any]] = None) -> str:
    """TOML text of nested dicts / lists of dicts (arrays of tables), deterministic key order.
    ``docs`` (as from :func:`field_docs`) adds each field's docstring as a trailing comment."""
    lines: list[str] = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []

    def emit(d: Mapping[str, Any], prefix: str, dd_: Optional[Mapping[str, Any]] = None) -> None:
        dd_ = dd_ or {}
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)
                   and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
        for k in sorted(scalars):
            doc = dd_.get(k)
            comment = f"  # {doc}" if isinstance(doc, str) and doc else ""
            lines.append(f"{_toml_key(k)} = {_toml_value(scalars[k])}{comment}")
        for k in sorted(d):
            v = d[k]
            name = f"{prefix}{_toml_key(k)}"
            sub_any = dd_.get(k)
            sub: dict[str, Any] = sub_any if isinstance(sub_any, dict) else {}
            head_doc = f"  # {sub['__doc__']}" if sub.get("__doc__") else ""
            if isinstance(v, dict):
                lines.append("")
                lines.append(f"[{name}]{head_doc}")
                emit(v, name + ".", sub)
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for idx, item in enumerate(v):
                    lines.append("")
                    lines.append(f"[[{name}]]  # {k}[{idx}]" + (f": {sub['__doc__']}" if sub.get("__doc__") else ""))
                    emit(item, name + ".", sub)

    emit(data, "", docs)
    return "\n".join(lines).strip("\n") + "\n"


# ----------------------------------------------------------------------------- servo / plant
def _dd() -> Any:
    import ddscara  # noqa: PLC0415

    return ddscara


def load_servo(robot: Any, path: Optional[PathLike] = None) -> Any:
    """``ServoConfig.paper_default(robot)`` with the file's values applied (None: the defaults)."""
    dd = _dd()
    cfg = dd.ServoConfig.paper_default(robot)
    if path is not None:
        apply_dict(cfg, read_toml(path), str(path))
    return cfg


def load_plant(robot: Any, path: Optional[PathLike] = None) -> Any:
    """``PlantConfig.paper_default(robot)`` with the file's values applied (None: the defaults)."""
    dd = _dd()
    cfg = dd.PlantConfig.paper_default(robot)
    if path is not None:
        apply_dict(cfg, read_toml(path), str(path))
    return cfg


def config_toml(cfg: Any, header: str = "") -> str:
    """Every field of a bound configuration as commented TOML text."""
    return dumps_toml(to_dict(cfg), header, field_docs(cfg))


def dump_config(cfg: Any, path: PathLike, header: str = "") -> Path:
    """Writes every field of a bound configuration as TOML, atomically."""
    return atomic_write_text(path, config_toml(cfg, header))
