"""Atomic, deterministic file output for the command line and the report.

Every file is first written to a temporary name in the target's directory and then renamed over
the target (``os.replace``), so a reader never sees a half-written file and an interrupted run
leaves the previous output intact. Numbers are written with a fixed format so that re-running a
command on the same input yields byte-identical files.
"""
from __future__ import annotations

import csv
import io as _io
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, "os.PathLike[str]"]

#: Significant digits written for floating-point numbers in CSV and JSON files.
FLOAT_DIGITS = 10


def atomic_write_bytes(path: PathLike, data: bytes) -> Path:
    """Writes ``data`` to ``path`` atomically (temporary file beside it, fsync, rename).

    Creates missing parent directories. Returns the target path.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + target.name + ".", suffix=".tmp", dir=str(target.parent))
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return target


def atomic_write_text(path: PathLike, text: str) -> Path:
    """Writes UTF-8 ``text`` to ``path`` atomically (``\\n`` line endings)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def format_float(x: float) -> str:
    """Deterministic text for a number: ``FLOAT_DIGITS`` significant digits, ``nan``/``inf`` spelled out."""
    if isinstance(x, (bool, np.bool_)):
        return "1" if x else "0"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    v = float(x)
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if v == 0.0:
        return "0"
    return f"{v:.{FLOAT_DIGITS}g}"


def csv_text(header: Sequence[str], columns: Sequence[npt.ArrayLike]) -> str:
    """CSV text of equally long 1-D columns under ``header``.

    Non-numeric cells (strings) are written as they are.
    """
    if len(header) != len(columns):
        raise ValueError(f"csv: {len(header)} header names but {len(columns)} columns")
    cols = [np.asarray(c) for c in columns]
    n = {c.shape[0] if c.ndim else 1 for c in cols}
    if len(n) > 1:
        raise ValueError(f"csv: columns have different lengths {sorted(n)}")
    rows = n.pop() if n else 0
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(header))
    for i in range(rows):
        row = []
        for c in cols:
            v = c[i] if c.ndim else c.item()
            row.append(v if isinstance(v, str) or (isinstance(v, np.str_)) else format_float(v))
        w.writerow(row)
    return buf.getvalue()


def write_csv(path: PathLike, header: Sequence[str], columns: Sequence[npt.ArrayLike]) -> Path:
    """Writes columns as CSV atomically; see :func:`csv_text`."""
    return atomic_write_text(path, csv_text(header, columns))


def write_rows_csv(path: PathLike, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
    """Writes row-wise data (strings and numbers mixed) as CSV atomically."""
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(header))
    for r in rows:
        w.writerow([v if isinstance(v, str) else format_float(v) for v in r])
    return atomic_write_text(path, buf.getvalue())


def read_csv(path: PathLike) -> dict[str, np.ndarray]:
    """Reads a numeric CSV with a header row into ``{column name: float array}``.

    Raises ``ValueError`` naming the file, the line and the cell that is not a number.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ValueError(f"{p}: cannot read ({e.strerror})") from None
    reader = csv.reader(_io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise ValueError(f"{p}: empty file (expected a header row)") from None
    data: list[list[float]] = [[] for _ in header]
    for lineno, row in enumerate(reader, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise ValueError(f"{p}: line {lineno} has {len(row)} cells, the header has {len(header)}")
        for k, cell in enumerate(row):
            try:
                data[k].append(float(cell))
            except ValueError:
                raise ValueError(f"{p}: line {lineno}, column '{header[k]}': '{cell}' is not a number") from None
    return {h: np.asarray(d, dtype=float) for h, d in zip(header, data)}


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return [_jsonable(v) for v in x.tolist()]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        if not math.isfinite(v):
            return None  # JSON has no NaN/Inf
        return float(format_float(v))
    if x is None or isinstance(x, str):
        return x
    return str(x)


def json_text(obj: Any) -> str:
    """Deterministic JSON: sorted keys, ``FLOAT_DIGITS`` significant digits, NaN/Inf as null."""
    return json.dumps(_jsonable(obj), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def write_json(path: PathLike, obj: Any) -> Path:
    """Writes ``obj`` (dicts, lists, numbers, numpy arrays) as JSON atomically."""
    return atomic_write_text(path, json_text(obj))
