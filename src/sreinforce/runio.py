"""The run directory: config.json, metrics.csv, timing.csv, model.pt, summary.json.

See docs/run-format.md. ``summary.json`` is written last and atomically: its presence means the
run finished. Every file is replaced atomically (temp file, fsync, rename) or appended row by
row with a flush, so a crash never leaves a half-written JSON file.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

from sreinforce.errors import UserError

FORMAT_VERSION = 1
METRICS_COLUMNS = ("episode", "return", "length", "loss", "sampler",
                   "is_ratio_mean", "is_ratio_max", "is_ess", "is_clip_frac")
TIMING_COLUMNS = ("episode", "wall_seconds", "steps_per_second", "rollout_seconds",
                  "update_seconds", "sr_wait_seconds")


def check_new_dir(out: Path) -> None:
    """``out`` can be a run directory: a directory or nothing, under a writable directory."""
    if out.exists() and not out.is_dir():
        raise UserError(f"--out '{out}' is a file, not a directory")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"--out '{out}': '{parent}' is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"--out '{out}': '{parent}' is not writable")


def make_dir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create --out '{out}': {exc.strerror or exc}") from None


def atomic_write(path: Path, data: bytes | str) -> None:
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_json(path: Path, obj: Any) -> None:
    atomic_write(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def read_json(path: Path) -> Any:
    with open(path) as f:
        return json.load(f)


def fmt(value: Any) -> str:
    """CSV cell: shortest round-trip repr for floats, empty for None."""
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


class CsvLog:
    """Append-only CSV with a header, flushed after every row."""

    def __init__(self, path: Path, columns: tuple[str, ...]) -> None:
        self.path, self.columns = Path(path), columns
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._f = open(self.path, "a", newline="")
        if new:
            self._f.write(",".join(columns) + "\n")
            self._f.flush()

    def write(self, row: dict[str, Any]) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow([fmt(row.get(c)) for c in self.columns])
        self._f.write(buf.getvalue())
        self._f.flush()

    def size(self) -> int:
        """Bytes written so far (every row is flushed)."""
        return self._f.tell()

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
