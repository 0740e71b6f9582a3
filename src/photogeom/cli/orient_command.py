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
import math
import sys
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from photogeom.cli import _tables
from photogeom.cli._bounds import bounded_float, bounded_int, file_name
from photogeom.core.validation import quote
from photogeom.errors import InputError, PhotogeomError
from photogeom.parallelogram import OrientationResult, orient_parallelogram, problem_from_json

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

#: Batch input columns. Required: u1..v4. Optional (empty cell = unknown / default):
#: id (copied through), u0, v0 (principal point; required for frame pixel), focal_length
#: (empty: estimated from --shape), sigma, X1, Y1, Z1, ..., X4, Y4, Z4 (object coordinates).
INPUT_COLUMNS = (
    ["id"]
    + [f"{a}{i}" for i in range(1, 5) for a in "uv"]
    + ["u0", "v0", "focal_length", "sigma"]
    + [f"{a}{i}" for i in range(1, 5) for a in "XYZ"]
)
_CORNERS = [f"{a}{i}" for i in range(1, 5) for a in "uv"]
_OBJECT = [f"{a}{i}" for i in range(1, 5) for a in "XYZ"]

#: Batch output columns (exterior orientation columns only when object coordinates are
#: given; sd_* are standard deviations from the refinement's covariances).
OUTPUT_COLUMNS = (
    ["id", "status", "message"]
    + ["d1", "d2", "d3", "d4"]
    + [f"m{i}{a}" for i in range(1, 5) for a in "xyz"]
    + ["width_height_ratio", "angle_deg", "focal_length", "focal_length_source"]
    + ["rect_statistic", "rect_p_value", "rect_accepted"]
    + ["X0", "Y0", "Z0", "omega_deg", "phi_deg", "kappa_deg", "scale"]
    + ["sd_width_height_ratio", "sd_angle_deg", "sd_focal_length", "warnings"]
)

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
_CHUNK = 5_000
MAX_INDENT = 16
_NUMERIC = set(INPUT_COLUMNS) - {"id"}


def register(subparsers: Any) -> None:
    """Add the ``orient`` subcommand."""
    parser = subparsers.add_parser(
        "orient",
        help="exterior orientation from the four image corners of a parallelogram",
        description="Direct exterior orientation from a parallelogram (van den Heuvel 1997). "
        "INPUT.json holds the input fields of docs/parallelogram.md (image_points, frame, "
        "principal_point, focal_length, shape, object_points, sigma, alpha, second_image, "
        "refine); the result JSON is printed on stdout.",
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
    pairs: list[tuple[str, str]], options: dict[str, Any], scheduler: str | None, quiet: bool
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
    try:
        kwargs = problem_from_json(data)
    except RecursionError:
        raise InputError(f"{file_name(args.input)}: JSON nested too deeply") from None
    if args.no_refine:
        kwargs["refine"] = False
    result = orient_parallelogram(**kwargs)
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
    missing = [c for c in _CORNERS if c not in t]
    if missing:
        raise InputError(f"batch: missing column {missing[0]}; required columns are u1..v4")
    unknown = [c for c in t if c not in INPUT_COLUMNS]
    if unknown:
        raise InputError(
            f"batch: unknown column {quote(unknown[0])}; valid columns are "
            f"{', '.join(INPUT_COLUMNS)}"
        )
    n = len(t[_CORNERS[0]])
    uv = np.stack([_tables.numbers(t, c) for c in _CORNERS], -1).reshape(n, 4, 2)
    col = {c: _tables.numbers(t, c) for c in ("u0", "v0", "focal_length", "sigma") if c in t}
    if frame == "pixel" and ("u0" not in col or "v0" not in col):
        raise InputError("batch: columns u0 and v0 are required with frame pixel")
    pp = np.stack([col["u0"], col["v0"]], -1) if "u0" in col and "v0" in col else np.zeros((n, 2))
    focal = col.get("focal_length", np.full(n, np.nan))
    sigma = col.get("sigma", np.full(n, np.nan))
    sigma = np.where(np.isnan(sigma), 1.0, sigma)
    obj = None
    if any(c in t for c in _OBJECT):
        obj = np.stack(
            [_tables.numbers(t, c) if c in t else np.full(n, np.nan) for c in _OBJECT], -1
        ).reshape(n, 4, 3)
    out: dict[str, list[Any]] = {c: [None] * n for c in OUTPUT_COLUMNS}
    for i, message in t.row_errors.items():
        out["status"][i], out["message"][i] = "invalid_input", message
    out["id"] = list(t["id"]) if "id" in t else list(range(1, n + 1))
    show = progress if progress is not None else (n >= _PROGRESS_ROWS or sys.stderr.isatty())
    bar = None
    if show and n:
        from tqdm import tqdm

        bar = tqdm(total=n, unit="problem", file=sys.stderr, desc="photogeom orient")
    given = ~np.isnan(focal)
    try:
        for start in range(0, n, _CHUNK):
            rows = np.arange(start, min(n, start + _CHUNK))
            for sel in (rows[given[rows]], rows[~given[rows]]):
                if sel.size:
                    _solve_rows(out, sel, uv, pp, focal, sigma, obj, shape, frame, alpha, refine)
            if bar is not None:
                bar.update(rows.size)
    finally:  # closed before an interruption's message
        if bar is not None:
            bar.close()
    if obj is None:
        for c in ("X0", "Y0", "Z0", "omega_deg", "phi_deg", "kappa_deg", "scale"):
            del out[c]
    return out


def _bad_sigma_rows(sigma: np.ndarray) -> np.ndarray:
    return ~(sigma > 0) | ~np.isfinite(sigma)


def _refuse_bad_rows(
    out: dict[str, list[Any]],
    sel: np.ndarray,
    pp: np.ndarray,
    focal: np.ndarray,
    sigma: np.ndarray,
    obj: np.ndarray | None = None,
) -> np.ndarray:
    """Give the rows of ``sel`` with a bad sigma, principal point or focal length their
    status and message; returns the others (and not those refused when read)."""
    bad_sigma = _bad_sigma_rows(sigma[sel])
    bad_pp = ~np.all(np.isfinite(pp[sel]), axis=-1)
    bad_f = ~np.isnan(focal[sel]) & ~((focal[sel] > 0) & np.isfinite(focal[sel]))
    bad_obj = (
        np.zeros(sel.size, dtype=bool) if obj is None else np.isinf(obj[sel]).any(axis=(-2, -1))
    )
    for mask, msg in (
        (bad_sigma, "sigma: must be positive"),
        (bad_pp, "principal_point: expected numbers in u0 and v0"),
        (bad_f, "focal_length: must be a positive finite number"),
        (bad_obj, "object_points: contains inf (leave a cell empty for an unknown one)"),
    ):
        for i in sel[mask]:
            if out["status"][i] is None:
                out["status"][i], out["message"][i] = "invalid_input", msg
    refused = np.array([out["status"][i] is not None for i in sel], dtype=bool)
    return sel[~(bad_sigma | bad_pp | bad_f | bad_obj | refused)]


def _solve_rows(
    out: dict[str, list[Any]],
    sel: np.ndarray,
    uv: np.ndarray,
    pp: np.ndarray,
    focal: np.ndarray,
    sigma: np.ndarray,
    obj: np.ndarray | None,
    shape: Any,
    frame: str,
    alpha: float,
    refine: bool,
) -> None:
    keep = _refuse_bad_rows(out, sel, pp, focal, sigma, obj)
    if keep.size == 0:
        return
    f = focal[keep]
    given = not np.isnan(f[0])
    if not given and shape == "parallelogram":
        for i in keep:
            out["status"][i] = "invalid_input"
            out["message"][i] = (
                "focal_length: required unless --shape is rectangle or width_height_ratio=R"
            )
        return
    kwargs = {"frame": frame, "shape": shape, "alpha": alpha, "refine": refine}
    arrays = {"image_points": uv, "principal_point": pp, "sigma": sigma, "object_points": obj}
    if given:
        arrays["focal_length"] = focal
    _solve_kept(out, keep, arrays, kwargs)


def _solve_kept(
    out: dict[str, list[Any]],
    keep: np.ndarray,
    arrays: dict[str, np.ndarray | None],
    kwargs: dict[str, Any],
) -> None:
    """orient_parallelogram on the rows ``keep`` (errors="status"). Should it raise for the
    block (it is not meant to), the block is bisected so that only the rows at fault fail."""
    rows: dict[str, Any] = {k: None if v is None else v[keep] for k, v in arrays.items()}
    try:
        res = orient_parallelogram(**rows, **kwargs, errors="status")
    except (PhotogeomError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        if keep.size > 1:
            half = keep.size // 2
            _solve_kept(out, keep[:half], arrays, kwargs)
            _solve_kept(out, keep[half:], arrays, kwargs)
            return
        i = int(keep[0])
        out["status"][i] = "invalid_input" if isinstance(exc, ValueError) else "degenerate"
        out["message"][i] = str(exc)[:200]
        return
    _put_result(out, keep, res)


def _put_result(out: dict[str, list[Any]], keep: np.ndarray, res: OrientationResult) -> None:
    """The result of the rows ``keep`` into the output columns (NaN as None)."""

    def put(name: str, values: Any) -> None:
        col = out[name]
        for i, v in zip(keep, np.asarray(values).tolist(), strict=True):
            col[i] = None if isinstance(v, float) and math.isnan(v) else v

    put("status", res.status)
    put("message", res.message)
    for k in range(4):
        put(f"d{k + 1}", res.distances[:, k])
        for a, axis in enumerate("xyz"):
            put(f"m{k + 1}{axis}", res.model_points[:, k, a])
    put("width_height_ratio", res.width_height_ratio)
    put("angle_deg", res.angle_deg)
    put("focal_length", res.focal_length)
    put("focal_length_source", np.full(keep.size, res.focal_length_source))
    rect = res.rectangularity
    if rect is not None:
        put("rect_statistic", rect.statistic)
        put("rect_p_value", rect.p_value)
        accepted = [
            bool(a) if s == "ok" else None for a, s in zip(rect.accepted, res.status, strict=True)
        ]
        put("rect_accepted", np.array(accepted, dtype=object))
    eo = res.exterior_orientation
    if eo is not None:
        for a, name in enumerate(("X0", "Y0", "Z0")):
            put(name, eo.projection_centre[:, a])
        for a, name in enumerate(("omega_deg", "phi_deg", "kappa_deg")):
            put(name, eo.omega_phi_kappa_deg[:, a])
        put("scale", eo.scale)
    for key in ("width_height_ratio", "angle_deg", "focal_length"):
        if key in res.covariance:
            put(f"sd_{key}", np.sqrt(res.covariance[key]))
    put("warnings", np.array(["; ".join(w) for w in res.warnings], dtype=object))
