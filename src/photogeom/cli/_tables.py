"""The batch tables of ``photogeom orient --batch``: CSV and Parquet in, atomically out.

Reading: a UTF-8 CSV (a BOM, as Excel writes it, is accepted) or a Parquet file, at most
:data:`MAX_TABLE_BYTES` bytes and :data:`MAX_ROWS` rows. A header with a duplicate column
is refused; a row with too few or too many cells, and a cell that is not a number where
one is expected, cost only that row (its status "invalid_input" with a message naming the
column and the line), never the table. A Parquet column of booleans, dates, lists, ...
where numbers are expected is refused.

Writing: to a temporary file in the target's directory, renamed over the target when
complete; an error, SIGINT or SIGTERM leaves the old output intact and no partial file.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import re
import signal
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from photogeom.cli._bounds import file_name
from photogeom.core.validation import quote
from photogeom.errors import InputError

__all__: list[str] = []

MAX_TABLE_BYTES = 4 * 1024**3  # 4 GiB
MAX_ROWS = 20_000_000
_NUMBER = re.compile(
    r"[+-]?(([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?|inf|infinity|nan)", re.IGNORECASE
)
csv.field_size_limit(1 << 20)  # a cell of more than 1 MiB is not a number


class Table(dict[str, list[Any]]):
    """Columns as lists, with the rows' problems found while reading (row -> message) and
    the rows' names for messages ("line 7" of a CSV, "row 5" of a Parquet file)."""

    def __init__(self, columns: dict[str, list[Any]], where: list[str] | None = None) -> None:
        super().__init__(columns)
        self.row_errors: dict[int, str] = {}
        self.where = where

    def place(self, i: int) -> str:
        """Where row ``i`` is in the file."""
        return self.where[i] if self.where is not None else f"row {i + 1}"


def kind(path: str) -> str:
    """ "csv" or "parquet", by the extension of ``path``."""
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        return "csv"
    if suffix in (".parquet", ".pq"):
        return "parquet"
    raise InputError(f"{file_name(path)}: unknown table type {quote(suffix)}; use .csv or .parquet")


def parquet() -> Any:
    """pyarrow.parquet, imported lazily; an InputError (exit 2) when it is missing."""
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise InputError(
            "reading/writing Parquet needs pyarrow: pip install 'photogeom[parquet]'"
        ) from None
    return pq


def check_output(path: str) -> None:
    """Refuse an output path before the work: its type, its directory."""
    if kind(path) == "parquet":
        parquet()
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise InputError(f"--out: no directory {quote(str(parent))}")
    if Path(path).is_dir():
        raise InputError(f"--out: {quote(path)} is a directory")


def _check_size(path: str) -> None:
    size = os.stat(path).st_size
    if size > MAX_TABLE_BYTES:
        raise InputError(f"{file_name(path)}: {size:,} bytes, the maximum is {MAX_TABLE_BYTES:,}")


def _header(header: list[str], path: str) -> list[str]:
    names = [h.strip() for h in header]
    seen: set[str] = set()
    for h in names:
        if h in seen:
            raise InputError(f"{file_name(path)}: duplicate column {quote(h)}")
        seen.add(h)
    return names


def read_csv(path: str) -> Table:
    """A CSV file (header row) as a Table of str cells."""
    _check_size(path)
    with open(path, newline="", encoding="utf-8-sig") as f:
        reader = csv.reader(f)
        try:
            header = _header(next(reader), path)
            cols: dict[str, list[Any]] = {h: [] for h in header}
            where: list[str] = []
            errors: dict[int, str] = {}
            for row in reader:
                i = len(where)
                if i >= MAX_ROWS:
                    raise InputError(f"{file_name(path)}: more than {MAX_ROWS:,} rows")
                where.append(f"line {reader.line_num}")
                if len(row) != len(header):
                    errors[i] = (
                        f"line {reader.line_num}: {len(row)} cells, the header has {len(header)}"
                    )
                    row = (row + [""] * len(header))[: len(header)]
                for h, v in zip(header, row, strict=True):
                    cols[h].append(v)
        except StopIteration:
            raise InputError(f"{file_name(path)}: empty file, expected a header row") from None
        except (UnicodeDecodeError, csv.Error) as exc:
            raise InputError(f"{file_name(path)}: not a readable CSV file ({exc})"[:200]) from None
    table = Table(cols, where)
    table.row_errors = errors
    return table


def read_parquet(path: str, numeric: set[str]) -> Table:
    """A Parquet file as a Table; the ``numeric`` columns must hold numbers (or text)."""
    pq = parquet()
    _check_size(path)
    import pyarrow.types as pt

    try:
        pf = pq.ParquetFile(path)
        schema = pf.schema_arrow
        if pf.metadata.num_rows > MAX_ROWS:
            raise InputError(f"{file_name(path)}: more than {MAX_ROWS:,} rows")
        names = _header([str(n) for n in schema.names], path)
        for name, typ in zip(names, schema.types, strict=True):
            ok = pt.is_integer(typ) or pt.is_floating(typ) or pt.is_decimal(typ)
            ok = ok or pt.is_string(typ) or pt.is_large_string(typ) or pt.is_null(typ)
            if name in numeric and not ok:
                raise InputError(
                    f"{file_name(path)}: column {quote(name)}: expected numbers, got {typ}"
                )
        return Table(pf.read().to_pydict())
    except (OSError, ValueError) as exc:
        if isinstance(exc, (FileNotFoundError, InputError)):
            raise
        raise InputError(f"{file_name(path)}: not a readable Parquet file ({exc})"[:200]) from None


def numbers(table: Table, name: str) -> np.ndarray:
    """A column as float64 (empty cells NaN); a cell that is not a number records its row's
    error in ``table.row_errors`` and reads as NaN."""
    values = table[name]
    out = np.empty(len(values))
    for i, v in enumerate(values):
        if v is None or (isinstance(v, str) and v.strip() == ""):
            out[i] = np.nan
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            try:
                out[i] = float(v)
            except OverflowError:  # a Parquet decimal or int beyond the float range
                out[i] = math.inf
        elif isinstance(v, str) and len(v) <= 400 and _NUMBER.fullmatch(v.strip()):
            out[i] = float(v.strip())
        else:
            out[i] = np.nan
            table.row_errors.setdefault(
                i, f"column {name}, {table.place(i)}: not a number: {quote(v)}"
            )
    return out


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt while the block runs (so the temporary file is
    removed); outside the main thread (no signals there) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def write_atomic(columns: dict[str, list[Any]], path: str) -> None:
    """Write columns as CSV or Parquet (by extension): a temporary file in the same
    directory, renamed over ``path`` once complete; removed on any failure."""
    target = Path(path)
    with sigterm_as_interrupt():
        fd, tmp = tempfile.mkstemp(
            dir=target.resolve().parent, prefix=f".{target.name}.", suffix=".part"
        )
        try:
            os.chmod(tmp, _mode(target))
            with os.fdopen(fd, "wb") as fb:
                if kind(path) == "parquet":
                    import pyarrow as pa

                    parquet().write_table(pa.table(columns), fb)
                else:
                    with io.TextIOWrapper(fb, encoding="utf-8", newline="") as f:
                        _write_csv(columns, f)
            os.replace(tmp, target)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise


def _mode(target: Path) -> int:
    """The permissions of the output: the old file's, else those of a new file (umask)."""
    try:
        return target.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0o022)
        os.umask(umask)
        return 0o666 & ~umask


def _write_csv(columns: dict[str, list[Any]], f: Any) -> None:
    names = list(columns)
    n = len(next(iter(columns.values()))) if columns else 0
    w = csv.writer(f)
    w.writerow(names)
    for i in range(n):
        w.writerow(["" if _missing(columns[k][i]) else columns[k][i] for k in names])


def _missing(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))
