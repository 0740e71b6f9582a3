"""orient_dataframe for pandas and dask DataFrames against the table batch of the command.

The same rows through ``photogeom orient``'s table batch (``solve_table``) and through
``orient_dataframe`` give the same columns, the same status and message per row and the
same numbers bit for bit, whatever the split of a dask DataFrame into partitions.
"""

import dask
import dask.dataframe as dd
import numpy as np
import pandas as pd
import pytest

from pg_cases import random_cases
from photogeom.cli.orient_command import OUTPUT_COLUMNS, solve_table
from photogeom.core.camera import photo_to_pixel
from photogeom.errors import InputError
from photogeom.parallelogram._dataframe import (
    OUTPUT_COLUMNS as FRAME_OUTPUT_COLUMNS,
)
from photogeom.parallelogram._dataframe import (
    TEXT_COLUMNS,
    orient_columns,
    orient_dataframe,
)

PP = (640.0, 480.0)
N = 120


def _frame(n=N, seed=5, objects=True):
    """Rectangles in pixels, P4's object point unknown; bad rows: a NaN corner (3),
    collinear corners (7), sigma -1 (11), focal length 0 (13), text 'abc' in v2 (5), an
    estimated focal length (19); a text column of numbers and an int column."""
    case = random_cases(np.random.default_rng(seed), n, rectangle=True)
    uv = photo_to_pixel(case.photo_points, PP).reshape(n, 8)
    cols = {"id": [f"r{i}" for i in range(n)]}
    for i in range(1, 5):
        cols[f"u{i}"], cols[f"v{i}"] = uv[:, 2 * i - 2].copy(), uv[:, 2 * i - 1].copy()
    cols |= {"u0": np.full(n, 640, dtype=np.int64), "v0": np.full(n, PP[1])}
    cols |= {"focal_length": case.focal_length.copy(), "sigma": np.full(n, 0.5)}
    if objects:
        for k in range(1, 4):
            for a, axis in enumerate("XYZ"):
                cols[f"{axis}{k}"] = case.object_points[:, k - 1, a].copy()
    cols["u1"][3] = np.nan
    cols["u1"][7], cols["v1"][7], cols["u2"][7], cols["v2"][7] = 0, 0, 100, 0
    cols["u3"][7], cols["v3"][7] = 200, 0
    cols["sigma"][11], cols["focal_length"][13], cols["focal_length"][19] = -1, 0, np.nan
    v2 = [repr(v) for v in cols["v2"].tolist()]
    v2[5] = "abc"
    cols["v2"] = v2
    return pd.DataFrame(cols, index=pd.RangeIndex(1000, 1000 + n))


def _as_table(df):
    """The DataFrame as the command's table: columns of Python values (NaN as None)."""
    return {c: [None if _nan(v) else v for v in df[c].tolist()] for c in df.columns}


def _nan(v):
    return v is None or v is pd.NA or (isinstance(v, float) and v != v)


def _assert_equal(frame, table):
    assert list(frame.columns) == list(table)
    for c in table:
        got = [None if _nan(v) else v for v in frame[c].tolist()]
        assert got == table[c], c  # == on floats: bit for bit but for the sign of zero


def test_pandas_equals_the_table_batch():
    df = _frame()
    out = orient_dataframe(df, shape="rectangle")
    want = solve_table(_as_table(df), shape="rectangle", progress=False)
    _assert_equal(out, want)
    assert (out.index == df.index).all()
    status = out["status"].tolist()
    assert [status[i] for i in (3, 5, 7, 11, 13, 19)] == [
        "invalid_input",
        "invalid_input",
        "degenerate",
        "invalid_input",
        "invalid_input",
        "ok",
    ]
    assert out["message"][1005] == "column v2, row 6: not a number: 'abc'"
    assert status.count("ok") == N - 5
    numeric = [c for c in out.columns if c not in (*TEXT_COLUMNS, "id", "rect_accepted")]
    assert all(out[c].dtype == np.float64 for c in numeric)
    assert all(out[c].dtype == pd.StringDtype() for c in TEXT_COLUMNS)
    assert out["rect_accepted"].dtype == pd.BooleanDtype() and out["id"].dtype == df["id"].dtype
    assert out.loc[1000, "focal_length_source"] == "given"
    assert out.loc[1019, "focal_length_source"] == "rectangle"  # estimated from the shape


def test_the_columns_are_those_of_the_command():
    assert FRAME_OUTPUT_COLUMNS == OUTPUT_COLUMNS
    out = orient_dataframe(_frame(24, objects=False), shape="rectangle", refine=False)
    assert "X0" not in out.columns and len(out.columns) == len(OUTPUT_COLUMNS) - 7


@pytest.mark.parametrize("npartitions", [1, 3, 7])
def test_dask_is_lazy_and_equal_whatever_the_split(npartitions):
    df = _frame()
    lazy = orient_dataframe(dd.from_pandas(df, npartitions=npartitions), shape="rectangle")
    assert isinstance(lazy, dd.DataFrame)
    assert lazy.npartitions == npartitions
    assert list(lazy.columns) == OUTPUT_COLUMNS
    with dask.config.set(scheduler="sync"):
        got = lazy.compute()
    _assert_equal(got, solve_table(_as_table(df), shape="rectangle", progress=False))
    assert (got.index == df.index).all()


def test_a_message_counts_the_rows_of_its_partition():
    df = _frame(24)
    df.loc[1014, "v2"] = "xyz"  # row 3 of the second partition of 12 rows
    lazy = orient_dataframe(dd.from_pandas(df, npartitions=2), shape="rectangle")
    with dask.config.set(scheduler="sync"):
        message = lazy.compute()["message"]
    assert message[1005] == "column v2, row 6: not a number: 'abc'"
    assert message[1014] == "column v2, row 3: not a number: 'xyz'"


def test_without_an_id_each_partition_counts_its_rows():
    df = _frame(24).drop(columns="id")
    lazy = orient_dataframe(dd.from_pandas(df, npartitions=2), frame="pixel", shape="rectangle")
    with dask.config.set(scheduler="sync"):
        ids = lazy.compute()["id"].tolist()
    assert ids == [*range(1, 13), *range(1, 13)]


def test_an_empty_frame_gives_the_empty_columns():
    df = _frame(24).iloc[:0]
    out = orient_dataframe(df, shape="rectangle")
    assert list(out.columns) == OUTPUT_COLUMNS and len(out) == 0


def test_a_dask_result_writes_to_parquet(tmp_path):
    df = _frame(24)
    lazy = orient_dataframe(dd.from_pandas(df, npartitions=2), shape="rectangle")
    with dask.config.set(scheduler="sync"):
        lazy.to_parquet(tmp_path / "out")
        back = dd.read_parquet(tmp_path / "out").compute()
    _assert_equal(back, solve_table(_as_table(df), shape="rectangle", progress=False))


def test_bad_tables_are_refused_at_once():
    with pytest.raises(InputError, match="expected a pandas or dask DataFrame, got dict"):
        orient_dataframe({"u1": [1.0]})
    df = _frame(24)
    with pytest.raises(InputError, match="missing column v3"):
        orient_dataframe(dd.from_pandas(df.drop(columns="v3"), npartitions=2))
    with pytest.raises(InputError, match="unknown column 'colour'"):
        orient_dataframe(dd.from_pandas(df.assign(colour=1.0), npartitions=2))
    with pytest.raises(InputError, match="duplicate column 'u1'"):
        orient_dataframe(pd.concat([df, df[["u1"]]], axis=1))
    with pytest.raises(InputError, match="expected a pandas or dask DataFrame, got Series"):
        orient_dataframe(dd.from_pandas(df, npartitions=2)["u1"])
    with pytest.raises(InputError, match="columns u0 and v0 are required with frame pixel"):
        orient_dataframe(df.drop(columns="u0"), shape="rectangle")


def test_orient_columns_reports_each_block_to_progress():
    df = _frame(24, objects=False)
    done = []
    table = _as_table(df.drop(columns=["id", "v2"]))
    columns = {k: np.array(v, dtype=float) for k, v in table.items()}
    columns["v2"] = df["v2"].replace("abc", "nan").astype(float).to_numpy()
    out = orient_columns(columns, frame="pixel", shape="rectangle", progress=done.append)
    assert done == [24]
    assert out["id"] == list(range(1, 25))
