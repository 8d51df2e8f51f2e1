"""Atomic file output (an interrupted run never leaves a half-written file), numeric CSV input, JSON-ready values."""

from __future__ import annotations

import csv
import json
import math
import numbers
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from motioncue.errors import MotioncueError


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temporary file in the same folder, fsync, rename)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".part")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_json(path: str | Path, obj) -> None:
    """Write ``obj`` as indented JSON atomically (non-finite numbers refused)."""
    atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def json_clean(x, drop_private: bool = False):
    """``x`` ready for strict JSON: a non-finite number becomes None, numpy scalars Python numbers, tuples lists;
    ``drop_private``: also leave out the keys that start with ``_`` (a result's arrays kept for plots)."""
    if isinstance(x, dict):
        return {k: json_clean(v, drop_private) for k, v in x.items()
                if not (drop_private and isinstance(k, str) and k.startswith("_"))}
    if isinstance(x, (list, tuple)):
        return [json_clean(v, drop_private) for v in x]
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        return x
    if isinstance(x, numbers.Integral):
        return int(x)
    x = float(x)
    return x if math.isfinite(x) else None


def read_csv_columns(path: str | Path, columns: tuple[str, ...], what: str):
    """Numeric columns of a CSV with a header row, as an array (rows x columns); errors name the file, row and column."""
    import numpy as np

    p = Path(path)
    try:
        with p.open(newline="") as f:
            rows = list(csv.DictReader(f))
    except FileNotFoundError:
        raise MotioncueError(f"{what} file not found: {p}") from None
    if not rows:
        raise MotioncueError(f"{p}: no data rows (expected header {','.join(columns)})")
    missing = [c for c in columns if c not in rows[0]]
    if missing:
        raise MotioncueError(f"{p}: missing column(s) {', '.join(missing)} (expected {','.join(columns)})")
    out = np.empty((len(rows), len(columns)))
    for i, row in enumerate(rows):
        for j, c in enumerate(columns):
            try:
                out[i, j] = float(row[c])
            except (TypeError, ValueError):
                raise MotioncueError(f"{p}: row {i + 2}, column {c}: not a number: {row[c]!r}") from None
    return out


@contextmanager
def staged_dir(final: str | Path) -> Iterator[Path]:
    """Yield a staging folder next to ``final``; on success its files move into ``final``.

    On any exception (including KeyboardInterrupt) the staging folder is removed and
    ``final`` keeps whatever it held before: nothing half-written appears there.
    """
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}.staging."))
    try:
        yield stage
        final.mkdir(parents=True, exist_ok=True)
        for f in sorted(stage.iterdir()):
            os.replace(f, final / f.name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def check_writable(path: str | Path, what: str, error: type[MotioncueError] = MotioncueError) -> Path:
    """A file path the run will write at its end, checked before anything runs: not a folder, its folder
    created if missing and tried with a temporary file. Raises ``error`` naming ``what`` and the path."""
    p = Path(path)
    if p.is_dir():
        raise error(f"{what} {p}: is a folder")
    folder = p.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{p.name}.", suffix=".check")
    except OSError as exc:
        raise error(f"{what} {p}: cannot write in folder {folder}: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(tmp)
    return p
