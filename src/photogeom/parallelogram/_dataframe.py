"""One orientation per row of a table: :func:`orient_columns` and :func:`orient_dataframe`.

The table batch of ``photogeom orient --batch`` and of a pandas or dask DataFrame: one
problem of van den Heuvel (1997) per row, the corners in the columns ``u1, v1, ..., u4,
v4`` (:data:`INPUT_COLUMNS`), the results in :data:`OUTPUT_COLUMNS` with a status and a
message per row. A bad row (an empty or non-numeric cell, collinear corners, a sigma that
is not positive, ...) gets ``status`` "invalid_input" or "degenerate" and a message that
names the problem; it never costs the other rows. The rows are solved in blocks of
:data:`BLOCK_ROWS` by :func:`photogeom.parallelogram.orient_parallelogram`, batched; a row's
result does not depend on the rows beside it, so any split of a table into partitions gives
the same numbers bit for bit.

pandas and dask are imported inside :func:`orient_dataframe` only (the extra
``photogeom[dask]``): this module, like the rest of the package, needs numpy alone.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from decimal import Decimal
from typing import Any

import numpy as np

from photogeom.core.validation import quote
from photogeom.errors import InputError, PhotogeomError
from photogeom.parallelogram._orient import orient_parallelogram
from photogeom.parallelogram._result import OrientationResult

__all__ = ["BLOCK_ROWS", "INPUT_COLUMNS", "OUTPUT_COLUMNS", "orient_columns", "orient_dataframe"]

#: Input columns. Required: u1..v4. Optional (empty cell = unknown / default): id (copied
#: through), u0, v0 (principal point; required for frame pixel), focal_length (empty:
#: estimated from the shape), sigma (empty: 1), X1, Y1, Z1, ..., X4, Y4, Z4 (object
#: coordinates; empty: unknown).
INPUT_COLUMNS = (
    ["id"]
    + [f"{a}{i}" for i in range(1, 5) for a in "uv"]
    + ["u0", "v0", "focal_length", "sigma"]
    + [f"{a}{i}" for i in range(1, 5) for a in "XYZ"]
)
CORNER_COLUMNS = [f"{a}{i}" for i in range(1, 5) for a in "uv"]
OBJECT_COLUMNS = [f"{a}{i}" for i in range(1, 5) for a in "XYZ"]
EXTERIOR_COLUMNS = ["X0", "Y0", "Z0", "omega_deg", "phi_deg", "kappa_deg", "scale"]

#: Output columns (the exterior orientation columns only when object coordinates are given;
#: sd_* are standard deviations from the refinement's covariances).
OUTPUT_COLUMNS = (
    ["id", "status", "message"]
    + ["d1", "d2", "d3", "d4"]
    + [f"m{i}{a}" for i in range(1, 5) for a in "xyz"]
    + ["width_height_ratio", "angle_deg", "focal_length", "focal_length_source"]
    + ["rect_statistic", "rect_p_value", "rect_accepted"]
    + EXTERIOR_COLUMNS
    + ["sd_width_height_ratio", "sd_angle_deg", "sd_focal_length", "warnings"]
)
#: The output columns of text (the others: id, rect_accepted a boolean, float64 numbers).
TEXT_COLUMNS = ("status", "message", "focal_length_source", "warnings")

#: Rows per call of orient_parallelogram (and per step of the progress callback).
BLOCK_ROWS = 5_000
_NUMBER = re.compile(
    r"[+-]?(([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?|inf|infinity|nan)", re.IGNORECASE
)


def cell_numbers(
    values: Any, name: str, row_errors: dict[int, str], place: Callable[[int], str]
) -> np.ndarray:
    """A column of cells as float64: numbers, numeric text, empty (NaN). A cell that is no
    number reads as NaN and records its row's error (the first one per row) in
    ``row_errors``; ``place(i)`` names row ``i`` in the message ("line 8", "row 7").

    Examples
    --------
    >>> errors = {}
    >>> cell_numbers(["1.5", "", None, 2, "abc"], "u1", errors, lambda i: f"row {i + 1}")
    array([1.5, nan, nan, 2. , nan])
    >>> errors
    {4: "column u1, row 5: not a number: 'abc'"}
    """
    out = np.empty(len(values))
    for i, v in enumerate(values):
        if v is None or (isinstance(v, str) and v.strip() == ""):
            out[i] = np.nan
        elif isinstance(v, (int, float, Decimal, np.integer, np.floating)) and not isinstance(
            v, (bool, np.bool_)
        ):
            try:
                out[i] = float(v)
            except OverflowError:  # a Parquet decimal or int beyond the float range
                out[i] = math.inf
        elif isinstance(v, str) and len(v) <= 400 and _NUMBER.fullmatch(v.strip()):
            out[i] = float(v.strip())
        else:
            out[i] = np.nan
            row_errors.setdefault(i, f"column {name}, {place(i)}: not a number: {quote(v)}")
    return out


def check_columns(names: list[str]) -> None:
    """Refuse a table without the corner columns, with a column not in INPUT_COLUMNS or
    with one column twice."""
    twice = next((c for i, c in enumerate(names) if c in names[:i]), None)
    if twice is not None:
        raise InputError(f"batch: duplicate column {quote(twice)}")
    missing = [c for c in CORNER_COLUMNS if c not in names]
    if missing:
        raise InputError(f"batch: missing column {missing[0]}; required columns are u1..v4")
    unknown = [c for c in names if c not in INPUT_COLUMNS]
    if unknown:
        raise InputError(
            f"batch: unknown column {quote(unknown[0])}; valid columns are "
            f"{', '.join(INPUT_COLUMNS)}"
        )


def orient_columns(
    columns: Mapping[str, np.ndarray],
    *,
    ids: list[Any] | None = None,
    row_errors: Mapping[int, str] | None = None,
    shape: Any = "parallelogram",
    frame: str = "pixel",
    alpha: float = 0.05,
    refine: bool = True,
    progress: Callable[[int], None] | None = None,
) -> dict[str, list[Any]]:
    """Solve one problem per row of a table of float columns.

    Parameters
    ----------
    columns : mapping of str to array, shape (n,)
        Float columns named as in :data:`INPUT_COLUMNS` (``id`` aside): u1..v4 required,
        NaN for an empty cell.
    ids : list, optional
        The rows' ids (copied to the output); default 1..n.
    row_errors : mapping of int to str, optional
        Rows already refused (a cell that is not a number...): status "invalid_input" and
        this message.
    shape, frame, alpha, refine
        As in :func:`photogeom.parallelogram.orient_parallelogram`, for every row.
    progress : callable, optional
        Called with the number of rows done after each block.

    Returns
    -------
    dict of str to list
        The output columns in :data:`OUTPUT_COLUMNS` order (without the exterior
        orientation columns when no object coordinate column is given), NaN as None.

    Examples
    --------
    A rectangle seen by a camera of focal length 1.5 (photo frame) and a row of
    collinear corners:

    >>> cols = {"u1": [-0.2836, 0], "v1": [-0.0714, 0], "u2": [0.2566, 1], "v2": [-0.0627, 0],
    ...         "u3": [0.3305, 2], "v3": [0.1859, 0], "u4": [-0.2558, 3], "v4": [0.2147, 0]}
    >>> out = orient_columns({k: np.array(v) for k, v in cols.items()},
    ...                      frame="photo", shape="rectangle", refine=False)
    >>> out["status"]
    ['ok', 'degenerate']
    >>> round(out["focal_length"][0], 2), round(out["width_height_ratio"][0], 2)
    (1.5, 2.0)
    """
    check_columns(list(columns))
    n = len(columns[CORNER_COLUMNS[0]])
    uv, pp, focal, sigma, obj = _input_arrays(columns, n, frame)
    out: dict[str, list[Any]] = {c: [None] * n for c in OUTPUT_COLUMNS}
    for i, message in (row_errors or {}).items():
        out["status"][i], out["message"][i] = "invalid_input", message
    out["id"] = list(ids) if ids is not None else list(range(1, n + 1))
    options = {"shape": shape, "frame": frame, "alpha": alpha, "refine": refine}
    given = ~np.isnan(focal)
    for start in range(0, n, BLOCK_ROWS):
        rows = np.arange(start, min(n, start + BLOCK_ROWS))
        for sel in (rows[given[rows]], rows[~given[rows]]):
            if sel.size:
                _solve_rows(out, sel, uv, pp, focal, sigma, obj, options)
        if progress is not None:
            progress(rows.size)
    if obj is None:
        for c in EXTERIOR_COLUMNS:
            del out[c]
    return out


def _input_arrays(
    columns: Mapping[str, Any], n: int, frame: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Corners (n, 4, 2), principal points (n, 2), focal lengths and sigmas (n,) and the
    object points (n, 4, 3) or None, from the float columns (NaN for an empty cell)."""
    uv = np.stack([_float(columns, c) for c in CORNER_COLUMNS], -1).reshape(n, 4, 2)
    nan = np.full(n, np.nan)
    if frame == "pixel" and ("u0" not in columns or "v0" not in columns):
        raise InputError("batch: columns u0 and v0 are required with frame pixel")
    pp = (
        np.stack([_float(columns, "u0"), _float(columns, "v0")], -1)
        if "u0" in columns and "v0" in columns
        else np.zeros((n, 2))
    )
    focal = _float(columns, "focal_length") if "focal_length" in columns else nan
    sigma = _float(columns, "sigma") if "sigma" in columns else nan
    sigma = np.where(np.isnan(sigma), 1.0, sigma)
    obj = None
    if any(c in columns for c in OBJECT_COLUMNS):
        obj = np.stack(
            [_float(columns, c) if c in columns else nan for c in OBJECT_COLUMNS], -1
        ).reshape(n, 4, 3)
    return uv, pp, focal, sigma, obj


def _float(columns: Mapping[str, Any], name: str) -> np.ndarray:
    return np.asarray(columns[name], dtype=np.float64)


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
    bad_sigma = ~(sigma[sel] > 0) | ~np.isfinite(sigma[sel])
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
    options: dict[str, Any],
) -> None:
    """The rows ``sel`` (all with a focal length or all without) into ``out``."""
    keep = _refuse_bad_rows(out, sel, pp, focal, sigma, obj)
    if keep.size == 0:
        return
    given = not np.isnan(focal[keep[0]])
    if not given and options["shape"] == "parallelogram":
        for i in keep:
            out["status"][i] = "invalid_input"
            out["message"][i] = (
                "focal_length: required unless --shape is rectangle or width_height_ratio=R"
            )
        return
    arrays = {"image_points": uv, "principal_point": pp, "sigma": sigma, "object_points": obj}
    if given:
        arrays["focal_length"] = focal
    _solve_kept(out, keep, arrays, options)


def _solve_kept(
    out: dict[str, list[Any]],
    keep: np.ndarray,
    arrays: dict[str, np.ndarray | None],
    options: dict[str, Any],
) -> None:
    """orient_parallelogram on the rows ``keep`` (errors="status"). Should it raise for the
    block (it is not meant to), the block is bisected so that only the rows at fault fail."""
    rows: dict[str, Any] = {k: None if v is None else v[keep] for k, v in arrays.items()}
    try:
        res = orient_parallelogram(**rows, **options, errors="status")
    except (PhotogeomError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        if keep.size > 1:
            half = keep.size // 2
            _solve_kept(out, keep[:half], arrays, options)
            _solve_kept(out, keep[half:], arrays, options)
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


# --------------------------------------------------------------------------------------
# pandas and dask
# --------------------------------------------------------------------------------------
def orient_dataframe(
    df: Any,
    *,
    shape: Any = "parallelogram",
    frame: str = "pixel",
    alpha: float = 0.05,
    refine: bool = True,
) -> Any:
    """Solve one problem per row of a pandas or dask DataFrame.

    Parameters
    ----------
    df : pandas.DataFrame or dask.dataframe.DataFrame
        Columns named as in :data:`INPUT_COLUMNS` (u1..v4 required; numbers, numeric text
        or empty cells).
    shape, frame, alpha, refine
        As in :func:`photogeom.parallelogram.orient_parallelogram`, for every row.

    Returns
    -------
    pandas.DataFrame or dask.dataframe.DataFrame
        The columns of :data:`OUTPUT_COLUMNS` (those of ``photogeom orient --batch``, the
        exterior orientation only when the input has object coordinate columns) on the
        index of ``df``: numbers as float64 (NaN when missing), status, message and the
        other text columns as objects. A dask DataFrame gives a dask DataFrame, lazily, one
        output partition per input partition. Without an ``id`` column, ids count the rows
        of each partition from 1, as the command does for each file.

    Raises
    ------
    InputError
        ``df`` is no DataFrame, a corner column is missing or a column is unknown (at once,
        also for a dask DataFrame). Bad rows are no error: each has its status and message.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"u1": [-0.2836, 0], "v1": [-0.0714, 0], "u2": [0.2566, 1],
    ...                    "v2": [-0.0627, 0], "u3": [0.3305, 2], "v3": [0.1859, "x"],
    ...                    "u4": [-0.2558, 3], "v4": [0.2147, 0]})
    >>> out = orient_dataframe(df, frame="photo", shape="rectangle", refine=False)
    >>> out[["status", "message"]].values.tolist()
    [['ok', ''], ['invalid_input', "column v3, row 2: not a number: 'x'"]]
    >>> print(round(out.loc[0, "focal_length"], 2))
    1.5
    """
    options = {"shape": shape, "frame": frame, "alpha": alpha, "refine": refine}
    if type(df).__module__.startswith("dask."):
        import dask.dataframe as dd

        if isinstance(df, dd.DataFrame):
            names = [str(c) for c in df.columns]
            check_columns(names)
            id_dtype = df["id"].dtype if "id" in names else None
            meta = _output_meta(names, id_dtype)
            return df.map_partitions(_orient_pandas, meta=meta, **options)
    try:
        import pandas as pd
    except ImportError:
        raise InputError("orient_dataframe needs pandas: pip install 'photogeom[dask]'") from None
    if not isinstance(df, pd.DataFrame):
        raise InputError(
            f"orient_dataframe: expected a pandas or dask DataFrame, got {type(df).__name__}"
        )
    return _orient_pandas(df, **options)


def _orient_pandas(df: Any, **options: Any) -> Any:
    """One pandas DataFrame (a partition) -> the output DataFrame on its index."""
    import pandas as pd

    names = [str(c) for c in df.columns]
    check_columns(names)
    row_errors: dict[int, str] = {}
    columns = {}
    for name, label in zip(names, df.columns, strict=True):
        if name == "id":
            continue
        series = df[label]
        if pd.api.types.is_numeric_dtype(series.dtype) and not pd.api.types.is_bool_dtype(
            series.dtype
        ):
            columns[name] = series.to_numpy(dtype=np.float64, na_value=np.nan)
        else:
            values = series.astype(object).where(series.notna(), None).tolist()
            columns[name] = cell_numbers(values, name, row_errors, lambda i: f"row {i + 1}")
    ids = df["id"].tolist() if "id" in names else None
    out = orient_columns(columns, ids=ids, row_errors=row_errors, **options)
    id_dtype = df["id"].dtype if "id" in names else None
    return _as_frame(out, df.index, _output_meta(names, id_dtype))


def _output_meta(names: list[str], id_dtype: Any = None) -> Any:
    """The empty output DataFrame (columns and dtypes) for an input with columns ``names``:
    id of the input's dtype (int64 when counted), status, message, focal_length_source and
    warnings strings, rect_accepted a nullable boolean, the others float64."""
    import pandas as pd

    with_eo = any(c in names for c in OBJECT_COLUMNS)
    dtypes: dict[str, Any] = {c: np.dtype(np.float64) for c in OUTPUT_COLUMNS}
    dtypes |= {c: pd.StringDtype() for c in TEXT_COLUMNS}
    dtypes |= {"id": np.dtype(np.int64) if id_dtype is None else id_dtype}
    dtypes["rect_accepted"] = pd.BooleanDtype()
    cols = [c for c in OUTPUT_COLUMNS if with_eo or c not in EXTERIOR_COLUMNS]
    return pd.DataFrame({c: pd.Series([], dtype=dtypes[c]) for c in cols})


def _as_frame(out: dict[str, list[Any]], index: Any, meta: Any) -> Any:
    import pandas as pd

    return pd.DataFrame(
        {c: pd.Series(out[c], index=index, dtype=meta[c].dtype) for c in meta.columns},
        index=index,
    )
