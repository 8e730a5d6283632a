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
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, "os.PathLike[str]"]

#: Significant digits written for floating-point numbers in CSV and JSON files.
FLOAT_DIGITS = 10


class WriteError(OSError):
    """An output file could not be written; the message names the file the caller asked for."""

    def __str__(self) -> str:
        return str(self.strerror)


def atomic_write_bytes(path: PathLike, data: bytes) -> Path:
    """Writes ``data`` to ``path`` atomically (temporary file beside it, fsync, rename).

    Creates missing parent directories. Returns the target path. An ``OSError`` names ``path``
    (never the temporary name); a Ctrl-C leaves no temporary behind (:mod:`ddscara.interrupt`).
    """
    from . import interrupt  # noqa: PLC0415

    target = Path(path)
    tmp = ""
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        with interrupt.deferred():  # the temporary is registered as soon as it exists
            fd, tmp = tempfile.mkstemp(prefix="." + target.name + ".", suffix=".tmp", dir=str(target.parent))
            interrupt.track(tmp)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
        interrupt.untrack(tmp)
    except BaseException as e:
        if tmp:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
            interrupt.untrack(tmp)
        if isinstance(e, OSError) and not isinstance(e, WriteError):
            raise WriteError(e.errno, f"cannot write {path}: {e.strerror or e}") from None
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


#: Name of the file that lists the files of the run that wrote a staged folder (:func:`commit_staged_dir`).
MANIFEST = "manifest.json"


def staging_dir(target: PathLike) -> Path:
    """A new empty folder to build ``target``'s next contents in (removed by a Ctrl-C): beside
    ``target``, or inside it (``.partial-*``) when its parent cannot be written."""
    from . import interrupt  # noqa: PLC0415

    t = Path(os.path.abspath(target))
    if t.exists() and not t.is_dir():
        raise WriteError(20, f"cannot write into {target}: it is a file, not a folder")

    def make(where: Path, prefix: str) -> str:
        with interrupt.deferred():
            d = tempfile.mkdtemp(prefix=prefix, dir=str(where))
            interrupt.track(d, is_dir=True)
        return d

    try:
        t.parent.mkdir(parents=True, exist_ok=True)
        try:
            d = make(t.parent, f".{t.name}.partial-")
        except PermissionError:
            if not t.is_dir():
                raise
            d = make(t, ".partial-")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(d, 0o777 & ~umask)  # as mkdir would make it (mkdtemp makes it private)
    except OSError as e:
        raise WriteError(e.errno, f"cannot write into {target}: {e.strerror or e}") from None
    return Path(d)


def discard_staging_dir(staging: PathLike) -> None:
    """Removes a folder made by :func:`staging_dir` (an interrupted or failed run)."""
    from . import interrupt  # noqa: PLC0415

    shutil.rmtree(staging, ignore_errors=True)
    interrupt.untrack(str(staging))


def _listed(folder: Path) -> set[str]:
    """Files listed by the manifest of a previous run in ``folder`` (empty if none or unreadable)."""
    try:
        data = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        return {str(x) for x in data.get("files", []) if isinstance(x, str) and "/" not in x} | {MANIFEST}
    except (OSError, ValueError, AttributeError):
        return set()


def commit_staged_dir(staging: PathLike, target: PathLike) -> Path:
    """Makes the complete folder ``staging`` the contents of ``target``, with Ctrl-C held back.

    ``staging`` gets a :data:`MANIFEST` listing its files. If ``target`` does not exist, or holds
    only the files of a previous run (those its manifest lists), the folders are swapped by renames;
    otherwise (files of other origin, ``target`` is a symbolic link, the working directory or above
    it, or ``staging`` is inside it) the run's
    files are renamed into ``target`` one by one, the previous run's other files removed and other
    files kept. Either way ``target`` never mixes the files of two runs.
    """
    from . import interrupt  # noqa: PLC0415

    src, dst = Path(staging), Path(os.path.abspath(target))
    new = sorted(os.listdir(src))
    atomic_write_text(src / MANIFEST, json_text({"files": new}))
    new.append(MANIFEST)
    with interrupt.deferred():
        if not dst.exists():
            os.rename(src, dst)
            interrupt.untrack(str(src))
            return dst
        old = _listed(dst)
        inside = src.parent == dst
        foreign = [e for e in os.listdir(dst) if e not in old and e not in new and not (inside and e == src.name)]
        cwd = Path.cwd().resolve()
        here = dst.resolve()
        if not foreign and not inside and not dst.is_symlink() and here != cwd and here not in cwd.parents:
            aside = Path(tempfile.mkdtemp(prefix=f".{dst.name}.old-", dir=str(dst.parent)))
            os.rename(dst, aside / dst.name)
            os.rename(src, dst)
            interrupt.untrack(str(src))
            shutil.rmtree(aside, ignore_errors=True)
            return dst
        for e in new:
            os.replace(src / e, dst / e)
        for e in old - set(new):
            p = dst / e
            if p.is_file() or p.is_symlink():
                p.unlink()
        os.rmdir(src)
        interrupt.untrack(str(src))
    return dst
