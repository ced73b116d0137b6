"""The results table on disk: Parquet or CSV, written once at the end, with a journal for resume.

While a sweep runs, every finished batch's records are appended to ``OUT.journal.jsonl`` (one
JSON object per line, flushed and fsync'ed), so a sweep killed at any moment keeps every batch
that finished. Rerunning with the same ``OUT`` reads the table and the journal, skips the jobs
whose ids it finds, and at the end writes the whole table (atomically: a temporary file renamed)
and removes the journal. JSON and Parquet keep every float bit for bit; CSV is read back with
round-trip float parsing.

- **One sweep per out file.** A sweep holds an exclusive lock (``fcntl.flock``) on ``OUT.lock``
  from before it reads ``OUT`` until it has written it; the lock file names the holder (pid,
  host, start time, command). A second sweep on the same ``OUT`` refuses to start
  (:class:`OutFileBusy`, naming the holder): it neither waits nor joins.
- **The job list.** The journal's first line (a header) and the Parquet table's metadata hold the
  fingerprint of the job list the file is for (:func:`~biped_env.experiments.jobs.sweep_fingerprint`
  of its job ids); a CSV table's fingerprint is computed from its job ids.
- **A damaged journal** (not UTF-8, not JSON, a JSON value that is not a record, a record
  without a ``job_id``) raises :class:`JournalError` naming the file and the line. Only its last
  line may be incomplete (the sweep was killed while writing it): that line is skipped with a
  :class:`JournalWarning`, and cut off before the journal is appended to again.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["FORMATS", "table_format", "journal_path", "lock_path", "Journal", "JournalError",
           "JournalWarning", "OutFileBusy", "OutLock", "RecordTypeError", "Existing", "load_records",
           "load_existing",
           "check_record_types", "check_out_path", "to_frame", "write_table", "table_fingerprint",
           "close_inherited_files"]

FORMATS = ("parquet", "csv")
_SUFFIXES = {".parquet": "parquet", ".pq": "parquet", ".csv": "csv"}
# The Parquet schema metadata key of the sweep's description ({"fingerprint": ..., "jobs": n}).
METADATA_KEY = b"biped5afc.sweep"
# The journal's header lines: {"sweep": {"fingerprint": ..., "jobs": n}} (the last one counts).
HEADER_KEY = "sweep"

# File descriptors of this process's sweep (its out-file lock, its journal): a forked worker
# closes its copies (close_inherited_files), so that it holds neither.
_OWNED_FDS: set[int] = set()


class JournalError(ValueError):
    """A journal line that is not a record; the message names the file and the line."""


class JournalWarning(UserWarning):
    """An incomplete last journal line (a sweep killed while writing it) was skipped."""


class OutFileBusy(RuntimeError):
    """Another sweep holds the out file's lock; the message names it (pid, host, start time)."""


class RecordTypeError(ValueError):
    """A column of the existing records mixes types that a Parquet column cannot hold."""


def table_format(path: os.PathLike | str, fmt: str | None = None) -> str:
    """"parquet" or "csv": ``fmt`` if given, else from the file's suffix."""
    if fmt is not None:
        if fmt not in FORMATS:
            raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
        return fmt
    suffix = Path(path).suffix.lower()
    if suffix not in _SUFFIXES:
        raise ValueError(f"out: name a .parquet or .csv file (or pass format=), got {str(path)!r}")
    return _SUFFIXES[suffix]


def journal_path(path: os.PathLike | str) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".journal.jsonl")


def lock_path(path: os.PathLike | str) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".lock")


def check_out_path(path: os.PathLike | str) -> Path:
    """``path`` as a Path, or ValueError if it cannot be the table (a directory, a parent that is
    a file) — before anything is computed."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"out: {str(path)!r} is a directory; name a .parquet or .csv file in it")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"out: {str(parent)!r} is not a directory, so {str(path)!r} "
                                 f"cannot be created")
            break
    return path


def close_inherited_files() -> None:
    """In a forked worker: close the copies of the parent's lock and journal descriptors."""
    for fd in list(_OWNED_FDS):
        try:
            os.close(fd)
        except OSError:
            pass
    _OWNED_FDS.clear()


# ------------------------------------------------------------------------------------------ the lock
class OutLock:
    """An exclusive lock on ``OUT.lock`` for one sweep (a context manager).

    :meth:`acquire` raises :class:`OutFileBusy` naming the holder if another process holds it. The
    lock file is removed on :meth:`release`. Where ``fcntl`` is missing (Windows) there is no lock.
    """

    def __init__(self, out: os.PathLike | str) -> None:
        self.out = Path(out)
        self.path = lock_path(out)
        self._fd: int | None = None

    def acquire(self) -> OutLock:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read_holder(fd)
                os.close(fd)
                raise OutFileBusy(f"out: {str(self.out)!r} is in use by another sweep ({holder}); wait "
                                  f"for it to finish, or choose another --out") from None
            try:  # the holder may have removed the file between our open and our flock
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        holder = {"pid": os.getpid(), "host": socket.gethostname(),
                  "started": time.strftime("%Y-%m-%d %H:%M:%S %z"), "command": " ".join(sys.argv)}
        os.ftruncate(fd, 0)
        os.write(fd, (json.dumps(holder) + "\n").encode())
        os.fsync(fd)
        self._fd = fd
        _OWNED_FDS.add(fd)
        return self

    def release(self) -> None:
        if self._fd is None:
            return
        self.path.unlink(missing_ok=True)  # while still holding it: no one can have it meanwhile
        _OWNED_FDS.discard(self._fd)
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> OutLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _read_holder(fd: int) -> str:
    try:
        holder = json.loads(os.pread(fd, 4096, 0).decode())
        return (f"pid {holder['pid']} on host {holder['host']}, started {holder['started']}, "
                f"command: {holder['command']}")
    except (OSError, ValueError, KeyError, TypeError):
        return "holder unknown"


# --------------------------------------------------------------------------------------- the journal
def _json_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    return repr(value)


class Journal:
    """Append-only JSON lines of finished records; each :meth:`write` is durable on return.

    Opening it cuts off an incomplete last line (or ends a complete one with its newline), so
    that the next record starts on a line of its own. ``header``: written as a header line first.
    """

    def __init__(self, path: os.PathLike | str, header: dict[str, Any] | None = None) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        _repair_tail(self.path)
        self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()
        _OWNED_FDS.add(self._file.fileno())
        if header is not None:
            self._append(json.dumps({HEADER_KEY: header}) + "\n")

    def write(self, rows: Iterable[dict[str, Any]]) -> None:
        self._append("".join(json.dumps(row, default=_json_default) + "\n" for row in rows))

    def _append(self, text: str) -> None:
        self._file.write(text)
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        if not self._file.closed:
            _OWNED_FDS.discard(self._file.fileno())
            self._file.close()

    def remove(self) -> None:
        self.close()
        self.path.unlink(missing_ok=True)


def _repair_tail(path: Path) -> None:
    """Cut off an incomplete last line of ``path`` (or add the newline a complete one lacks)."""
    if not path.exists():
        return
    with open(path, "r+b") as file:
        size = file.seek(0, os.SEEK_END)
        if size == 0:
            return
        start = size
        tail = b""
        while start > 0:  # back to the last newline, in blocks
            step = min(65536, start)
            start -= step
            file.seek(start)
            block = file.read(step)
            tail = block + tail
            cut = block.rfind(b"\n")
            if cut >= 0:
                start += cut + 1
                tail = tail[cut + 1:]
                break
        if not tail:
            return
        if _complete_record(tail):
            file.seek(0, os.SEEK_END)
            file.write(b"\n")
        else:
            file.truncate(start)
        file.flush()
        os.fsync(file.fileno())


def _complete_record(raw: bytes) -> bool:
    try:
        value = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return False
    return isinstance(value, dict) and isinstance(value.get("job_id"), str)


def read_journal(path: os.PathLike | str) -> tuple[dict[str, Any] | None, list[tuple[int, dict[str, Any]]]]:
    """The journal's header (its last header line; None if it has none) and its records, each
    with its line number. Raises :class:`JournalError` naming the file and line of a line that is
    not a record; an incomplete last line is skipped with a :class:`JournalWarning`."""
    path = Path(path)
    data = path.read_bytes()
    lines = data.split(b"\n")
    torn = lines.pop()  # b"" when the file ends with its newline
    header = None
    rows: list[tuple[int, dict[str, Any]]] = []
    for number, raw in enumerate(lines, start=1):
        if not raw.strip():
            continue
        value = _parse_line(path, number, raw)
        if HEADER_KEY in value and "job_id" not in value:
            header = _header(path, number, value[HEADER_KEY])
        else:
            rows.append((number, value))
    if torn.strip():
        number = len(lines) + 1
        if _complete_record(torn):
            rows.append((number, json.loads(torn.decode("utf-8"))))
        else:
            warnings.warn(f"{path}, line {number}: incomplete (the sweep was killed while writing it); "
                          f"skipped: its job runs again", JournalWarning, stacklevel=2)
    return header, rows


def _parse_line(path: Path, number: int, raw: bytes) -> dict[str, Any]:
    where = f"{path}, line {number}"
    advice = "fix or delete that line (or delete the journal: its jobs then run again)"
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise JournalError(f"{where}: not UTF-8 text (byte {err.start}: {raw[err.start:err.start + 1]!r}); "
                           f"{advice}") from None
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise JournalError(f"{where}: not JSON ({err.msg}, column {err.colno}); {advice}") from None
    if not isinstance(value, dict):
        raise JournalError(f"{where}: a JSON {type(value).__name__} where a record (a JSON object) "
                           f"belongs; {advice}")
    if HEADER_KEY in value and "job_id" not in value:
        return value
    if not isinstance(value.get("job_id"), str):
        raise JournalError(f"{where}: a record without a job_id (a string); {advice}")
    return value


def _header(path: Path, number: int, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict) or not isinstance(value.get("fingerprint"), str):
        raise JournalError(f"{path}, line {number}: a header without a fingerprint; fix or delete that line")
    return value


# ------------------------------------------------------------------------------------ existing records
def _read_table(path: Path, fmt: str):
    import pandas as pd

    if fmt == "parquet":
        return pd.read_parquet(path)
    # pandas < 3 parses floats to the nearest bit only with "round_trip"; 3.x does by default
    exact = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}
    return pd.read_csv(path, **exact)


def _rows(frame) -> list[dict[str, Any]]:
    rows = frame.to_dict(orient="records")
    return [{k: _plain(v) for k, v in row.items()} for row in rows]


def _plain(value: Any) -> Any:
    import numpy as np

    return value.item() if isinstance(value, np.generic) else value


def table_fingerprint(path: os.PathLike | str, fmt: str | None = None) -> str | None:
    """The job-list fingerprint stored in a Parquet table's metadata (None if it has none)."""
    path = Path(path)
    if table_format(path, fmt) != "parquet" or not path.exists():
        return None
    import pyarrow.parquet as pq

    metadata = pq.read_schema(path).metadata or {}
    try:
        return json.loads(metadata[METADATA_KEY])["fingerprint"]
    except (KeyError, ValueError, TypeError):
        return None


@dataclass
class Existing:
    """What an out file already holds: its records (table first, then journal; a later record of
    a job replaces an earlier one), where each came from, and the job-list fingerprints."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)
    table_ids: set[str] = field(default_factory=set)
    table_fingerprint: str | None = None
    journal_header: dict[str, Any] | None = None
    has_table: bool = False
    has_journal: bool = False

    @property
    def ids(self) -> set[str]:
        return {row["job_id"] for row in self.rows}


def load_existing(path: os.PathLike | str, fmt: str | None = None) -> Existing:
    """The records and fingerprints of the out file ``path`` and its journal."""
    from biped_env.experiments.jobs import sweep_fingerprint

    path = Path(path)
    fmt = table_format(path, fmt)
    found = Existing()
    if path.exists():
        table = _rows(_read_table(path, fmt))
        for n, row in enumerate(table):
            if not isinstance(row.get("job_id"), str):
                raise JournalError(f"{path}, row {n}: a record without a job_id")
        found.rows.extend(table)
        found.sources.extend(f"{path}, row {n}" for n in range(len(table)))
        found.has_table = True
        found.table_ids = {row["job_id"] for row in table}
        found.table_fingerprint = table_fingerprint(path, fmt) or sweep_fingerprint(found.table_ids)
    journal = journal_path(path)
    if journal.exists():
        found.has_journal = True
        found.journal_header, lines = read_journal(journal)
        found.rows.extend(row for _, row in lines)
        found.sources.extend(f"{journal}, line {n}" for n, _ in lines)
    return found


def load_records(path: os.PathLike | str, fmt: str | None = None) -> list[dict[str, Any]]:
    """The records already in ``path`` (the table) and its journal (an incomplete last line is
    skipped; a damaged line raises :class:`JournalError`)."""
    return load_existing(path, fmt).rows


_KIND_WORDS = {"number": "numbers", "bool": "booleans", "str": "strings"}


def _kind(value: Any) -> str | None:
    """What a table column can hold: None (missing), "number", "bool", "str", or "other"."""
    if value is None or (isinstance(value, float) and value != value):
        return None
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, (int, float)):
        return "number"
    if isinstance(value, str):
        return "str"
    import numpy as np

    if isinstance(value, np.bool_):
        return "bool"
    if isinstance(value, np.number):
        return "number"
    return "other"


def check_record_types(rows: Sequence[dict[str, Any]], sources: Sequence[str],
                       expected: dict[str, str] | None = None) -> None:
    """Raise :class:`RecordTypeError` naming the record (``sources[i]``), the column and the value
    if a column could not be written to Parquet: a value of another kind than ``expected[column]``
    ("number", "bool" or "str": what this sweep's records hold there), a column that mixes
    numbers, booleans and strings, or a value that is none of them (a list, a dict)."""
    expected = expected or {}
    frame = to_frame(rows)
    for column in frame.columns:
        values = frame[column]
        want = expected.get(column)
        if values.dtype != object and (want is None or _kind(values.dtype.type(0)) == want):
            continue
        present = values.map(_kind).dropna()
        counts = present.value_counts()
        if want is not None:
            odd_kinds = [k for k in counts.index if k != want]
            usual = f"where this sweep's records hold {_KIND_WORDS[want]}"
        else:
            odd_kinds = ["other"] if "other" in counts.index else list(counts.index[1:])
            common = [k for k in counts.index if k not in odd_kinds]
            usual = (f"where the other records hold {_KIND_WORDS[common[0]]}" if common
                     else "which no table column can hold")
        if not odd_kinds:
            continue
        i = int(present.index[present.isin(odd_kinds)][0])
        value = values[i]
        raise RecordTypeError(f"{sources[i]}: column {column!r} holds {value!r} ({type(value).__name__}) "
                              f"{usual}; the table could not be written: fix or delete that record, "
                              f"and rerun")


def to_frame(rows: Sequence[dict[str, Any]]):
    """The records as a pandas DataFrame (columns: the union of the records' keys, in order)."""
    import pandas as pd

    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    return pd.DataFrame(list(rows), columns=list(columns))


def write_table(frame, path: os.PathLike | str, fmt: str | None = None,
                sweep: dict[str, Any] | None = None) -> Path:
    """Write ``frame`` to ``path`` as Parquet or CSV, atomically (temporary file, then rename).
    ``sweep``: the sweep's description ({"fingerprint": ..., "jobs": n}), kept in a Parquet
    table's metadata."""
    path = check_out_path(path)
    fmt = table_format(path, fmt)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(frame, preserve_index=False)
        if sweep is not None:
            table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                                   METADATA_KEY: json.dumps(sweep).encode()})
        pq.write_table(table, tmp)
    else:
        frame.to_csv(tmp, index=False)
    os.replace(tmp, path)
    return path
