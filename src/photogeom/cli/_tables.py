"""The batch tables of ``photogeom orient --batch``: CSV and Parquet in, atomically out.

Reading: a UTF-8 CSV (a BOM, as Excel writes it, is accepted) or a Parquet file, at most
:data:`MAX_TABLE_BYTES` bytes and :data:`MAX_ROWS` rows. A header with a duplicate column
is refused; a row with too few or too many cells, and a cell that is not a number where
one is expected, cost only that row (its status "invalid_input" with a message naming the
column and the line), never the table. A Parquet column of booleans, dates, lists, ...
where numbers are expected is refused.

Writing: to a temporary file in the target's directory, renamed over the target when
complete; an error, SIGINT or SIGTERM leaves the old output intact and no partial file.

Partitions: ``--batch`` a directory or a glob of table files is a partitioned batch, one
output file of the same name per input file in the directory ``--out``
(:func:`partitions`); the partitions run here one after another or on the workers of a
dask.distributed scheduler (:func:`dask_client`, :func:`run_partitions`; distributed is
imported there only, the extra ``photogeom[dask]``).
"""

from __future__ import annotations

import contextlib
import csv
import glob
import io
import math
import os
import re
import signal
import threading
import uuid
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from photogeom._files import atomic_file
from photogeom.cli._bounds import file_name
from photogeom.core.validation import quote
from photogeom.errors import InputError
from photogeom.parallelogram import cell_numbers

__all__: list[str] = []

MAX_TABLE_BYTES = 4 * 1024**3  # 4 GiB
MAX_ROWS = 20_000_000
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
    error in ``table.row_errors`` and reads as NaN (the cells of a data frame read alike:
    :func:`photogeom.parallelogram.cell_numbers`)."""
    return cell_numbers(table[name], name, table.row_errors, table.place)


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
    with sigterm_as_interrupt(), atomic_file(path) as fb:
        if kind(path) == "parquet":
            import pyarrow as pa

            parquet().write_table(pa.table(columns), fb)
        else:
            text = io.TextIOWrapper(fb, encoding="utf-8", newline="")
            _write_csv(columns, text)
            text.flush()
            text.detach()  # atomic_file closes the file


def _write_csv(columns: dict[str, list[Any]], f: Any) -> None:
    names = list(columns)
    n = len(next(iter(columns.values()))) if columns else 0
    w = csv.writer(f)
    w.writerow(names)
    for i in range(n):
        w.writerow(["" if _missing(columns[k][i]) else columns[k][i] for k in names])


def _missing(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


# --------------------------------------------------------------------------------------
# partitioned batches
# --------------------------------------------------------------------------------------
MAX_PARTITIONS = 100_000
MAX_LOCAL_WORKERS = 256
#: Seconds to wait for the scheduler of ``--scheduler ADDRESS`` to answer.
CONNECT_TIMEOUT = 20
_GLOB = re.compile(r"[*?[]")
_TABLE_SUFFIXES = (".csv", ".parquet", ".pq")
_ADDRESS = re.compile(r"(tcp|tls|ucx|ws|wss)://[A-Za-z0-9._\[\]:-]{1,200}", re.ASCII)
_LOCAL = re.compile(r"local:([0-9]{1,4})", re.ASCII)


def partitions(batch: str, out: str) -> list[tuple[str, str]] | None:
    """The (input, output) paths of a partitioned batch, or None when ``batch`` is one file.

    ``batch`` is a directory (its .parquet, .pq and .csv files) or a glob; each output has
    the name of its input, in the directory ``out`` (made when missing). Refused: no file,
    two inputs of one name, ``out`` a file or the inputs' own directory.
    """
    if Path(batch).is_dir():
        found = [str(p) for p in Path(batch).iterdir()]
    elif _GLOB.search(batch):
        found = glob.glob(batch)
    else:
        return None
    files = sorted(
        Path(f).resolve()
        for f in found
        if Path(f).suffix.lower() in _TABLE_SUFFIXES
        and not Path(f).name.startswith(".")
        and Path(f).is_file()
    )
    if not files:
        raise InputError(f"--batch: no .parquet or .csv file in {quote(batch)}")
    if len(files) > MAX_PARTITIONS:
        raise InputError(f"--batch: {len(files):,} files, the maximum is {MAX_PARTITIONS:,}")
    seen: set[str] = set()
    for f in files:
        if f.name in seen:
            raise InputError(
                f"--batch: two partitions named {quote(f.name)}; outputs keep the names"
            )
        seen.add(f.name)
    target = Path(out).resolve()
    if target.exists() and not target.is_dir():
        raise InputError(f"--out: {quote(out)} is a file; a partitioned batch writes a directory")
    if not target.parent.is_dir():
        raise InputError(f"--out: no directory {quote(str(target.parent))}")
    if any(f.parent == target for f in files):
        raise InputError("--out: the directory of the input partitions; choose another")
    if any(kind(str(f)) == "parquet" for f in files):
        parquet()
    target.mkdir(exist_ok=True)
    return [(str(f), str(target / f.name)) for f in files]


def remove_stale_parts(targets: Sequence[str]) -> None:
    """Remove the temporary files of ``targets`` that a worker killed while writing left."""
    for t in targets:
        path = Path(t)
        for part in glob.glob(str(path.parent / f".{glob.escape(path.name)}.*.part")):
            with contextlib.suppress(OSError):
                os.unlink(part)


def check_scheduler(text: str) -> str:
    """``--scheduler``: ``local:N`` (1 to MAX_LOCAL_WORKERS) or a scheduler address."""
    local = _LOCAL.fullmatch(text)
    if (local is not None and 1 <= int(local.group(1)) <= MAX_LOCAL_WORKERS) or (
        local is None and _ADDRESS.fullmatch(text)
    ):
        distributed()
        return text
    raise InputError(
        f"--scheduler: expected tcp://HOST:PORT or local:N (N from 1 to {MAX_LOCAL_WORKERS}), "
        f"got {quote(text)}"
    )


def distributed() -> Any:
    """dask.distributed, imported lazily; an InputError (exit 2) when it is missing."""
    try:
        import distributed as dist
    except ImportError:
        raise InputError(
            "--scheduler needs the extra: pip install 'photogeom[dask]' "
            "(module distributed is missing)"
        ) from None
    return dist


@contextlib.contextmanager
def dask_client(address: str) -> Iterator[Any]:
    """A distributed.Client of the scheduler at ``address``, or of a LocalCluster of N
    worker processes (one thread each) for ``local:N``; closed (the cluster stopped) after."""
    dist = distributed()
    local = _LOCAL.fullmatch(address)
    if local is not None:
        with (
            dist.LocalCluster(
                n_workers=int(local.group(1)),
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            ) as cluster,
            dist.Client(cluster) as client,
        ):
            yield client
        return
    try:
        client = dist.Client(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise InputError(
            f"--scheduler: no scheduler answers at {quote(address)} ({exc})"[:200]
        ) from None
    with client:
        yield client


def run_partitions(
    solve: Callable[..., Any],
    pairs: Sequence[tuple[str, str]],
    options: dict[str, Any],
    client: Any = None,
) -> Iterator[tuple[tuple[str, str], Any]]:
    """``solve(source, target, options)`` for every pair: here one after another (``client``
    None) or as tasks of a distributed.Client; yields (pair, result) as each one finishes.

    A task whose worker dies is run again on another by the scheduler (the output file is
    written atomically, so a second run overwrites it with the same table); a partition on
    which workers died too often yields its ``distributed.KilledWorker`` as the result (any
    other exception of a task, too: it costs only its partition).
    """
    if client is None:
        for pair in pairs:
            yield pair, solve(*pair, options)
        return
    dist = distributed()
    run = uuid.uuid4().hex[:8]
    keys = [f"photogeom-orient-{Path(s).name}-{run}" for s, _ in pairs]
    futures = client.map(solve, *zip(*pairs, strict=True), options=options, key=keys, pure=False)
    pair_of = {f.key: pair for f, pair in zip(futures, pairs, strict=True)}
    for future in dist.as_completed(futures):
        try:
            result = future.result()
        except Exception as exc:  # KilledWorker, or a defect on that worker: that partition
            result = exc
        yield pair_of[future.key], result
