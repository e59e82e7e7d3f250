"""CSV tables: the one cell format and writer, and a sweep's resumable results table.

Cells: None is an empty cell, booleans ``true`` / ``false``, floats in full
precision (Python repr), any other value on one line. ``write_csv`` writes a
whole table at once (atomic rename); ``ResultsTable`` appends one fsync'ed line
per row, so a killed writer leaves only complete rows (at most a partial last
line, dropped on the next open), and holds a lock on the hidden file
``.<name>.lock`` next to the table while open (POSIX).
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

from ..model.errors import PymgranError

try:  # POSIX: a lock keeps two sweeps from writing one table
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None


class SweepError(PymgranError):
    """A sweep that cannot go on: an unreadable results table, an unreachable scheduler."""

    exit_code = 1


def cell(value, *, nonfinite: str | None = None) -> str:
    """One CSV cell: None -> "", booleans true / false, floats in full precision (repr;
    ``nonfinite`` replaces nan and inf when given), anything else on one line."""
    if value is None:
        return ""
    if type(value).__module__ == "numpy" and hasattr(value, "item"):  # a numpy scalar: its Python value
        value = value.item()
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if nonfinite is None or math.isfinite(value) else nonfinite
    return " ".join(str(value).split())  # one line, whatever it held


def csv_line(values, lineterminator: str = "\n") -> str:
    """One CSV line of already formatted cells."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator=lineterminator).writerow(values)
    return buf.getvalue()


def write_csv(path, rows, columns, *, nonfinite: str | None = None, lineterminator: str = "\r\n") -> Path:
    """Write rows (dicts by column; a missing key is an empty cell) under a header, atomically
    (a .part file renamed into place). Cells as :func:`cell`."""
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        f.write(csv_line(columns, lineterminator))
        for r in rows:
            f.write(csv_line([cell(r.get(c), nonfinite=nonfinite) for c in columns], lineterminator))
    os.replace(tmp, path)
    return path


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


class ResultsTable:
    """The sweep's CSV: resumed on open, one fsync'ed line per appended row.

    Use as a context manager; ``done`` holds the hashes that have an ok row."""

    def __init__(self, path, columns, retry=()):
        self.path = Path(path)
        self.columns = tuple(columns)
        self.retry = set(retry)
        self.done: set = set()
        self.kept_errors = 0
        self.dropped = 0  # partial or superseded lines removed on resume
        self._file = None
        self._lock = None

    # resume ---------------------------------------------------------------
    def _line(self, values) -> str:
        return csv_line(values)

    def _read(self) -> list | None:
        """The rows to keep (lists of strings), or None for an empty / headless file."""
        data = self.path.read_bytes()
        cut = data.rfind(b"\n")
        complete = data[: cut + 1]
        if cut + 1 < len(data):
            self.dropped += 1  # a line cut short by a kill
        try:
            text = complete.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise SweepError(f"{self.path} is not a pymgran sweep table (not UTF-8: {exc})") from None
        lines = list(csv.reader(io.StringIO(text)))
        if not lines:
            return None
        header = tuple(lines[0])
        if header != self.columns:
            raise SweepError(
                f"{self.path} has other columns than this sweep writes (another spec?); "
                f"use another --out file. Has: {', '.join(header)}; wants: {', '.join(self.columns)}"
            )
        i_hash, i_status = self.columns.index("scene_hash"), self.columns.index("status")
        by_hash: dict = {}
        order = []
        for row in lines[1:]:
            if len(row) != len(self.columns) or row[i_status] not in ("ok", "error"):
                self.dropped += 1
                continue
            h = row[i_hash]
            old = by_hash.get(h)
            if old is None:
                order.append(h)
                by_hash[h] = row
            else:
                self.dropped += 1
                if old[i_status] != "ok" and row[i_status] == "ok":
                    by_hash[h] = row
        keep = []
        for h in order:
            row = by_hash[h]
            if row[i_status] == "ok":
                self.done.add(h)
            elif h in self.retry:
                self.dropped += 1
                continue
            else:
                self.kept_errors += 1
            keep.append(row)
        return keep

    def _rewrite(self, rows) -> None:
        tmp = self.path.with_name(f".{self.path.name}.part")
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(self._line(self.columns))
            for row in rows:
                f.write(self._line(row))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)
        _fsync_dir(self.path.parent)

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if fcntl is not None:
            self._lock = open(self.path.with_name(f".{self.path.name}.lock"), "a")
            try:
                fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                self._lock.close()
                self._lock = None
                raise SweepError(f"another sweep is writing {self.path}") from None
        try:
            rows = self._read() if self.path.exists() else None
            if rows is None:
                self._rewrite([])
            elif self.dropped:
                self._rewrite(rows)
            self._file = open(self.path, "a", encoding="utf-8", newline="")
        except BaseException:
            self._unlock()
            raise
        return self

    def append(self, row: dict) -> None:
        """Write one row (a dict by column; missing keys are empty) as one line, durably."""
        self._file.write(self._line([cell(row.get(c)) for c in self.columns]))
        self._file.flush()
        os.fsync(self._file.fileno())
        if row.get("status") == "ok":
            self.done.add(row.get("scene_hash"))

    def _unlock(self):
        if self._lock is not None:
            self._lock.close()  # closing the file releases the lock
            self._lock = None

    def __exit__(self, *exc):
        if self._file is not None:
            self._file.close()
            self._file = None
        self._unlock()
        return False


def read_rows(path) -> list[dict]:
    """The complete rows of a sweep table as dicts of strings (a partial last line is left out)."""
    data = Path(path).read_bytes()
    text = data[: data.rfind(b"\n") + 1].decode("utf-8")
    return list(csv.DictReader(io.StringIO(text)))
