"""``photogeom orient``: van den Heuvel's (1997) orientation from a parallelogram.

``photogeom orient INPUT.json`` prints the result JSON (the fields of
:class:`photogeom.parallelogram.OrientationResult`, docs/parallelogram.md) on stdout;
``photogeom orient --batch IN.csv --out OUT.csv`` (CSV or Parquet, by extension) solves
one problem per row with a per-row status; ``--batch 'DIR/*.parquet' --out OUTDIR`` (a glob
or a directory of partitions) writes one output file per input file, here or spread over
the workers of a Dask scheduler (``--scheduler tcp://HOST:PORT`` or ``local:N``; docs/dask.md).
A partition is solved by :func:`solve_partition`, the one code path of every batch. The
batch columns are listed in
:data:`INPUT_COLUMNS` / :data:`OUTPUT_COLUMNS` and in docs/parallelogram.md. All file I/O
of the solver lives here, not in the core; pyarrow is imported only for Parquet (the extra
``photogeom[parquet]``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path
from typing import Any, NamedTuple

from photogeom.cli import _tables
from photogeom.cli._bounds import bounded_float, bounded_int, file_name
from photogeom.core.validation import quote
from photogeom.errors import InputError, PhotogeomError
from photogeom.parallelogram import BATCH_INPUT_COLUMNS as INPUT_COLUMNS
from photogeom.parallelogram import BATCH_OUTPUT_COLUMNS as OUTPUT_COLUMNS
from photogeom.parallelogram import (
    camera_problem_from_json,
    orient_camera,
    orient_columns,
    orient_parallelogram,
    problem_from_json,
)

__all__ = [
    "INPUT_COLUMNS",
    "OUTPUT_COLUMNS",
    "PartitionResult",
    "read_table",
    "register",
    "run",
    "solve_partition",
    "solve_table",
    "write_table",
]

#: The largest INPUT.json (one problem is a few hundred bytes).
MAX_JSON_BYTES = 1_000_000

_BATCH_HELP = f"""\
batch input columns (CSV header or Parquet names): {", ".join(INPUT_COLUMNS)}.
u1..v4 are required; an empty focal_length is estimated from --shape; empty X/Y/Z are
unknown object coordinates. Output columns: {", ".join(OUTPUT_COLUMNS)}.
status is ok, invalid_input or degenerate; message says why (a short row or a cell that
is not a number costs only its row). The output is written to a temporary file and renamed
when complete: an interrupted run leaves the old output intact.
partitions: --batch a directory or a quoted glob ('DIR/*.parquet') of .parquet/.csv files
writes one output of the same name per input into the directory --out; --scheduler
tcp://HOST:PORT spreads them over the workers of a running dask.distributed scheduler,
--scheduler local:N over N local worker processes (the extra photogeom[dask]); a worker
that dies has its partition run again elsewhere. A summary line ends the run.
limits: INPUT.json at most {MAX_JSON_BYTES:,} bytes; a batch table at most
{_tables.MAX_TABLE_BYTES:,} bytes and {_tables.MAX_ROWS:,} rows."""

_PROGRESS_ROWS = 20_000  # show a progress bar from this many rows (or on a TTY)
MAX_INDENT = 16
_NUMERIC = set(INPUT_COLUMNS) - {"id"}
_CORNERS = [f"{a}{i}" for i in range(1, 5) for a in "uv"]


def register(subparsers: Any) -> None:
    """Add the ``orient`` subcommand."""
    parser = subparsers.add_parser(
        "orient",
        help="exterior orientation from the four image corners of a parallelogram",
        description="Direct exterior orientation from a parallelogram (van den Heuvel 1997). "
        "INPUT.json holds the input fields of docs/parallelogram.md (image_points, frame, "
        "principal_point, focal_length, shape, object_points, sigma, alpha, second_image, "
        "refine, images, known_distance, sides, lines; or a list 'parallelograms' sharing "
        "one camera and/or 'axis_lines' of the object axes, docs/cameras.md); the result "
        "JSON is printed on stdout.",
        epilog=_BATCH_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("input", nargs="?", help="input JSON file ('-' for stdin)")
    parser.add_argument("--batch", metavar="IN", help="batch table (.csv or .parquet)")
    parser.add_argument("--out", metavar="OUT", help="batch output table (.csv or .parquet)")
    parser.add_argument(
        "--shape",
        default="parallelogram",
        help="batch: parallelogram, rectangle or width_height_ratio=R (default parallelogram)",
    )
    parser.add_argument("--frame", default="pixel", choices=("pixel", "photo"), help="batch")
    parser.add_argument(
        "--alpha",
        type=bounded_float(1e-12, 0.5),
        default=0.05,
        help="batch: test level, 1e-12 to 0.5 (0.05)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="partitioned batch: tcp://HOST:PORT of a dask scheduler, or local:N "
        f"(N from 1 to {_tables.MAX_LOCAL_WORKERS} worker processes); default: this process",
    )
    parser.add_argument("--no-refine", action="store_true", help="skip the refinement")
    parser.add_argument("--quiet", action="store_true", help="batch: no progress bar")
    parser.add_argument(
        "--indent",
        type=bounded_int(0, MAX_INDENT),
        default=2,
        help=f"JSON indent, 0 to {MAX_INDENT} (2; 0 prints one line)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; errors are PhotogeomErrors (exit 2 in the dispatcher). Every
    option is checked before the work starts."""
    if args.batch is None:
        return _run_one(args)
    if args.out is None:
        raise InputError("--out: required with --batch")
    if args.input is not None:
        raise InputError("give either INPUT.json or --batch IN, not both")
    shape = _shape_option(args.shape)
    scheduler = None if args.scheduler is None else _tables.check_scheduler(args.scheduler)
    options = {"shape": shape, "frame": args.frame, "alpha": args.alpha}
    options["refine"] = not args.no_refine
    pairs = _tables.partitions(args.batch, args.out)
    if pairs is None and scheduler is not None:  # one file as one task: absolute paths
        _tables.check_output(args.out)
        pairs = [(str(Path(args.batch).resolve()), str(Path(args.out).resolve()))]
    if pairs is not None:
        with _tables.sigterm_as_interrupt():
            return _run_partitions(pairs, options, scheduler, quiet=args.quiet)
    _tables.check_output(args.out)
    with _tables.sigterm_as_interrupt():  # SIGTERM, like SIGINT: exit 130, old output kept
        table = read_table(args.batch)
        out = solve_table(table, **options, progress=None if not args.quiet else False)
        write_table(out, args.out)
    return 0


class PartitionResult(NamedTuple):
    """What one partition gave: its rows, how many are ok, or why it was not solved."""

    name: str
    rows: int
    ok: int
    error: str | None = None


def solve_partition(source: str, target: str, options: dict[str, Any]) -> PartitionResult:
    """Read the table ``source``, solve each row (:func:`solve_table` with ``options``) and
    write the output to ``target`` atomically: one partition of a batch, in this process or
    as a task on a Dask worker. The same input gives the same file, so a task run again
    after its worker died overwrites the output with the same table. A partition that
    cannot be read or written is not solved (its error in the result); the others go on."""
    name = Path(source).name
    try:
        out = solve_table(read_table(source), **options, progress=False)
        write_table(out, target)
    except (PhotogeomError, OSError) as exc:
        return PartitionResult(name, 0, 0, f"{name}: {exc}")
    return PartitionResult(name, len(out["status"]), out["status"].count("ok"))


def _run_partitions(
    pairs: list[tuple[str, str]],
    options: dict[str, Any],
    scheduler: str | None,
    quiet: bool,
) -> int:
    """Every partition (here, or on the scheduler's workers), a progress bar over the
    finished partitions and one summary line; an InputError when a partition failed."""
    from tqdm import tqdm

    start = time.perf_counter()
    results: list[PartitionResult] = []
    with contextlib.ExitStack() as stack:
        client = None if scheduler is None else stack.enter_context(_tables.dask_client(scheduler))
        bar = stack.enter_context(
            tqdm(
                total=len(pairs),
                unit="partition",
                file=sys.stderr,
                disable=quiet,
                desc="photogeom orient",
            )
        )
        for (source, _), result in _tables.run_partitions(solve_partition, pairs, options, client):
            if not isinstance(result, PartitionResult):  # KilledWorker: the workers died
                name = Path(source).name
                result = PartitionResult(name, 0, 0, f"{name}: {type(result).__name__}: {result}")
            results.append(result)
            bar.update(1)
    _tables.remove_stale_parts([t for _, t in pairs])
    rows = sum(r.rows for r in results)
    ok = sum(r.ok for r in results)
    where = "this process" if scheduler is None else scheduler
    print(
        f"photogeom orient: {len(pairs):,} partition{'s' * (len(pairs) != 1)}, "
        f"{rows:,} rows: {ok:,} ok, "
        f"{rows - ok:,} refused ({where}, {time.perf_counter() - start:.1f} s)",
        file=sys.stderr,
    )
    failed = [r.error for r in results if r.error is not None]
    if failed:
        raise InputError(f"{len(failed)} of {len(pairs)} partitions not solved: {failed[0]}")
    return 0


def _read_json(name: str) -> Any:
    """The input JSON, at most MAX_JSON_BYTES, parsed; InputError for anything else."""
    if name == "-":
        raw = sys.stdin.buffer.read(MAX_JSON_BYTES + 1)
    else:
        with open(name, "rb") as f:
            raw = f.read(MAX_JSON_BYTES + 1)
    if len(raw) > MAX_JSON_BYTES:
        raise InputError(f"{file_name(name)}: more than {MAX_JSON_BYTES:,} bytes, the maximum")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{file_name(name)}: not a UTF-8 text file ({exc.reason})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{file_name(name)}: not valid JSON "
            f"({exc.msg} at line {exc.lineno}, column {exc.colno})"
        ) from None
    except RecursionError:
        raise InputError(f"{file_name(name)}: JSON nested too deeply") from None
    except ValueError as exc:  # an integer of more than 4,300 digits
        raise InputError(f"{file_name(name)}: not valid JSON ({str(exc)[:80]})") from None


def _run_one(args: argparse.Namespace) -> int:
    if args.input is None:
        raise InputError("give INPUT.json (or --batch IN --out OUT)")
    data = _read_json(args.input)
    solve: Any = orient_parallelogram
    try:
        if isinstance(data, dict) and ("parallelograms" in data or "axis_lines" in data):
            # one camera: several planes, object axes (docs/cameras.md)
            kwargs, solve = camera_problem_from_json(data), orient_camera
        else:
            kwargs = problem_from_json(data)
    except RecursionError:
        raise InputError(f"{file_name(args.input)}: JSON nested too deeply") from None
    if args.no_refine:
        kwargs["refine"] = False
    result = solve(**kwargs)
    indent = args.indent if args.indent > 0 else None
    print(json.dumps(result.to_json(), indent=indent, allow_nan=False))
    return 0


_SHAPE_CHOICES = "parallelogram, rectangle, width_height_ratio=R"
_RATIO = "width_height_ratio="


def _shape_option(text: str) -> Any:
    """``--shape`` -> the ``shape`` of orient_parallelogram."""
    if text in ("parallelogram", "rectangle"):
        return text
    if text.startswith(_RATIO):
        value = text[len(_RATIO) :]
        try:
            r = float(value)
        except ValueError:
            r = float("nan")
        if not 1e-6 <= r <= 1e6:  # the library's bound
            raise InputError(
                "--shape: width_height_ratio: expected a positive number, "
                f"got {quote(value)} (from 1e-06 to 1e+06)"
            )
        return {"width_height_ratio": r}
    raise InputError(f"--shape: unknown value {quote(text)}; valid choices are {_SHAPE_CHOICES}")


# --------------------------------------------------------------------------------------
# tables (photogeom.cli._tables)
# --------------------------------------------------------------------------------------
def read_table(path: str) -> dict[str, list[Any]]:
    """Columns of a CSV (header row) or Parquet file as lists (CSV cells as str); the rows'
    problems (a short row, ...) in ``.row_errors`` of the returned table."""
    if _tables.kind(path) == "parquet":
        return _tables.read_parquet(path, _NUMERIC)
    return _tables.read_csv(path)


def write_table(columns: dict[str, list[Any]], path: str) -> None:
    """Write columns (lists of equal length) as CSV or Parquet, by extension, atomically:
    a temporary file in the same directory renamed over ``path`` when complete."""
    _tables.write_atomic(columns, path)


def solve_table(
    table: dict[str, list[Any]],
    *,
    shape: Any = "parallelogram",
    frame: str = "pixel",
    alpha: float = 0.05,
    refine: bool = True,
    progress: bool | None = None,
) -> dict[str, list[Any]]:
    """Solve one problem per row; returns the output columns (OUTPUT_COLUMNS order).

    ``progress``: None shows a tqdm bar on stderr for long runs or a TTY; False never.
    """
    t = table if isinstance(table, _tables.Table) else _tables.Table(table)
    columns = {c: _tables.numbers(t, c) for c in t if c != "id"}
    n = len(t[_CORNERS[0]]) if _CORNERS[0] in t else 0
    show = progress if progress is not None else (n >= _PROGRESS_ROWS or sys.stderr.isatty())
    bar = None
    if show and n:
        from tqdm import tqdm

        bar = tqdm(total=n, unit="problem", file=sys.stderr, desc="photogeom orient")
    try:
        return orient_columns(
            columns,
            ids=list(t["id"]) if "id" in t else None,
            row_errors=t.row_errors,
            shape=shape,
            frame=frame,
            alpha=alpha,
            refine=refine,
            progress=None if bar is None else bar.update,
        )
    finally:  # closed before an interruption's message
        if bar is not None:
            bar.close()
