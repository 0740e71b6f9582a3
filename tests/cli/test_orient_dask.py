"""``photogeom orient --batch 'DIR/*.parquet' --out OUTDIR --scheduler ...`` on a real cluster.

A dataset of Parquet partitions (and one CSV partition) of generated rectangles with bad
rows mixed in (a NaN corner, collinear corners, a negative or zero sigma, an inf object
point, a text cell) is solved on a ``dask scheduler`` with two ``dask worker`` processes
(subprocesses on 127.0.0.1, random ports, no dashboard; each stops by itself when the test
run is gone: the scheduler after two idle minutes, the workers when the scheduler is), on
``local:2`` and in this process; every output must equal the single-process batch row for
row. Last, a worker is killed while it solves a partition: the output is still complete.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pg_cases import random_cases
from photogeom.cli import _tables, main
from photogeom.cli.orient_command import read_table, solve_table
from photogeom.core.camera import photo_to_pixel
from photogeom.parallelogram._dataframe import orient_dataframe

VENV_BIN = Path(sys.executable).parent
PP = (640.0, 480.0)
#: The rows of each partition that are bad, and why.
BAD_ROWS = {
    3: "nan corner",
    7: "collinear",
    11: "bad sigma",
    13: "zero sigma",
    17: "inf object point",
    19: "no focal length for a parallelogram",  # with --shape rectangle: estimated, ok
}


def partition_columns(seed: int, n: int, prefix: str) -> dict[str, list]:
    """One partition: n rectangles in pixel coordinates with object points P1..P3, ids
    ``prefix-i``, and the bad rows of :data:`BAD_ROWS`."""
    case = random_cases(np.random.default_rng(seed), n, rectangle=True)
    uv = photo_to_pixel(case.photo_points, PP).reshape(n, 8)
    cols: dict[str, np.ndarray | list] = {"id": [f"{prefix}-{i}" for i in range(n)]}
    for i in range(1, 5):
        cols[f"u{i}"], cols[f"v{i}"] = uv[:, 2 * i - 2].copy(), uv[:, 2 * i - 1].copy()
    cols["u0"], cols["v0"] = np.full(n, PP[0]), np.full(n, PP[1])
    cols["focal_length"] = case.focal_length.copy()
    cols["sigma"] = np.full(n, 0.5)
    for k in range(1, 4):  # P4 unknown
        for a, axis in enumerate("XYZ"):
            cols[f"{axis}{k}"] = case.object_points[:, k - 1, a].copy()
    cols["u1"][3] = np.nan
    for i, (u, v) in enumerate(((0, 0), (100, 0), (200, 0))):  # P1, P2, P3 on one line
        cols[f"u{i + 1}"][7], cols[f"v{i + 1}"][7] = u, v
    cols["sigma"][11], cols["sigma"][13] = -1.0, 0.0
    cols["X1"][17] = np.inf
    cols["focal_length"][19] = np.nan
    return {k: list(v) if isinstance(v, list) else v.tolist() for k, v in cols.items()}


def write_partitions(directory: Path, n_parts: int, n_rows: int, csv_part: bool = True) -> None:
    """``part-K.parquet`` for K < n_parts (the last one ``part-K.csv`` with a text cell
    that is not a number when ``csv_part``)."""
    directory.mkdir(parents=True, exist_ok=True)
    for k in range(n_parts):
        cols = partition_columns(100 + k, n_rows, f"p{k}")
        if csv_part and k == n_parts - 1:
            cols["v2"][23] = "abc"
            names = list(cols)
            with open(directory / f"part-{k}.csv", "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(names)
                for row in zip(*(cols[c] for c in names), strict=True):
                    w.writerow(
                        ["" if _nan(v) else repr(v) if isinstance(v, float) else v for v in row]
                    )
        else:
            pq.write_table(pa.table(cols), directory / f"part-{k}.parquet")


def _nan(v: object) -> bool:
    return isinstance(v, float) and v != v


def single_process(directory: Path, **options) -> dict[str, dict[str, list]]:
    """The reference: each partition through today's local batch (read_table, solve_table)."""
    return {
        p.name: solve_table(read_table(str(p)), progress=False, **options)
        for p in sorted(directory.iterdir())
    }


def assert_same_table(got: dict[str, list], want: dict[str, list], name: str) -> None:
    """Equal columns row for row: numbers bit for bit (NaN and empty alike), text equal."""
    assert list(got) == list(want), name
    for column in want:
        a, b = got[column], want[column]
        assert len(a) == len(b), (name, column)
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            x, y = (None if _missing(v) else v for v in (x, y))
            if isinstance(y, float) and not isinstance(x, float) and x is not None:
                x = float(x)  # a CSV output cell
            assert x == y or (repr(x) == repr(y)), f"{name} {column} row {i}: {x!r} != {y!r}"


def _missing(v: object) -> bool:
    return v is None or v is pd.NA or (isinstance(v, str) and v == "") or _nan(v)


def read_output(path: Path) -> dict[str, list]:
    """An output partition as Python values (Parquet), or the CSV text converted back."""
    if path.suffix == ".parquet":
        return pq.read_table(path).to_pydict()
    table = read_table(str(path))
    return {c: [_cell(v) for v in values] for c, values in table.items()}


def _cell(v: str) -> object:
    if v in ("True", "False"):
        return v == "True"
    try:
        return float(v)
    except ValueError:
        return v


class Cluster:
    """``dask scheduler`` and ``dask worker`` subprocesses (one process, one thread each)."""

    def __init__(self, workdir: Path, n_workers: int = 2) -> None:
        self.file = workdir / "scheduler.json"
        self.env = os.environ | {
            "DASK_DISTRIBUTED__SCHEDULER__IDLE_TIMEOUT": "120s",
            "PYTHONWARNINGS": "ignore",
        }
        self.scheduler = self._start(
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(self.file),
        )
        self._wait(lambda: self.file.exists() and self.file.stat().st_size > 0, "scheduler")
        self.address = json.loads(self.file.read_text())["address"]
        self.workers = [self.add_worker() for _ in range(n_workers)]
        self.client = None

    def wait_for_workers(self, n: int) -> None:
        """Connect this process's client and wait until n workers are there."""
        from distributed import Client

        self.client = Client(self.address, timeout=60)
        self.client.wait_for_workers(n, timeout=60)

    def _start(self, *args: str) -> subprocess.Popen:
        return subprocess.Popen(
            [str(VENV_BIN / "dask"), *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=self.env,
            start_new_session=True,
        )

    def add_worker(self) -> subprocess.Popen:
        return self._start(
            "worker",
            "--scheduler-file",
            str(self.file),
            "--nworkers",
            "1",
            "--nthreads",
            "1",
            "--no-nanny",
            "--no-dashboard",
            "--host",
            "127.0.0.1",
            "--death-timeout",
            "30",
        )

    @staticmethod
    def _wait(ready, what: str, timeout: float = 60.0) -> None:
        end = time.monotonic() + timeout
        while not ready():
            if time.monotonic() > end:
                raise TimeoutError(f"{what} not ready after {timeout} s")
            time.sleep(0.1)

    def stop(self) -> None:
        if self.client is not None:
            self.client.close()
        for proc in [*self.workers, self.scheduler]:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def photogeom(*args: str, **kwargs) -> subprocess.Popen:
    """``photogeom ARGS`` as a subprocess (stderr captured)."""
    return subprocess.Popen(
        [str(VENV_BIN / "photogeom"), *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


# --------------------------------------------------------------------------------------
# the tests
# --------------------------------------------------------------------------------------
N_PARTS, N_ROWS = 6, 400
SHAPE = ["--shape", "rectangle"]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """(input directory, the single-process outputs by file name)."""
    directory = tmp_path_factory.mktemp("batch") / "in"
    write_partitions(directory, N_PARTS, N_ROWS)
    return directory, single_process(directory, shape="rectangle")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("cluster"))
    try:
        c.wait_for_workers(2)
        yield c
    finally:
        c.stop()


def _check_outputs(out: Path, want: dict[str, dict[str, list]]) -> None:
    assert sorted(p.name for p in out.iterdir()) == sorted(want)  # no temporary file left
    for name, table in want.items():
        assert_same_table(read_output(out / name), table, name)


def _summary(err: str) -> str:
    lines = [line for line in err.splitlines() if re.search(r" partitions?, ", line)]
    assert len(lines) == 1, err
    return lines[0]


def _finish(proc: subprocess.Popen, timeout: float = 120) -> str:
    try:
        _, err = proc.communicate(timeout=timeout)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    return err


def test_partitions_in_this_process_equal_the_single_process_batch(dataset, tmp_path, capsys):
    directory, want = dataset
    out = tmp_path / "out"
    assert main(["orient", "--batch", str(directory / "part-*"), "--out", str(out), *SHAPE]) == 0
    _check_outputs(out, want)
    bad = {want[f"part-{k}.parquet"]["status"].count("ok") for k in range(N_PARTS - 1)}
    assert bad == {N_ROWS - 5}  # the five bad rows of BAD_ROWS refused, row 19 estimated
    csv_table = want[f"part-{N_PARTS - 1}.csv"]
    assert csv_table["message"][23] == "column v2, line 25: not a number: 'abc'"
    assert (
        csv_table["message"][7]
        == "image_points: three corners (P1, P2, P3) lie on or near one line"
    )
    refused = (N_PARTS - 1) * 5 + 6
    summary = _summary(capsys.readouterr().err)
    assert (
        f"6 partitions, {N_PARTS * N_ROWS:,} rows: {N_PARTS * N_ROWS - refused:,} ok, " in summary
    )
    assert f"{refused} refused (this process, " in summary


def test_a_scheduler_and_two_workers_give_the_same_outputs(dataset, cluster, tmp_path):
    directory, want = dataset
    out = tmp_path / "out"
    argv = ["orient", "--batch", str(directory), "--out", str(out), *SHAPE, "--quiet"]
    err = _finish(photogeom(*argv, "--scheduler", cluster.address))
    _check_outputs(out, want)
    assert f"({cluster.address}, " in _summary(err)
    assert len(cluster.client.run(os.getpid)) == 2


def test_one_file_is_one_task_on_the_scheduler(dataset, cluster, tmp_path, capsys):
    directory, want = dataset
    out = tmp_path / "one.csv"
    source = directory / f"part-{N_PARTS - 1}.csv"
    argv = ["orient", "--batch", str(source), "--out", str(out), *SHAPE, "--quiet"]
    assert main([*argv, "--scheduler", cluster.address]) == 0
    assert_same_table(read_output(out), want[source.name], "one file")
    assert f"1 partition, {N_ROWS:,} rows: " in _summary(capsys.readouterr().err)


def test_local_cluster_of_two_workers(dataset, tmp_path):
    directory, want = dataset
    out = tmp_path / "out"
    argv = ["orient", "--batch", f"{directory}/*.parquet", "--out", str(out), *SHAPE]
    err = _finish(photogeom(*argv, "--scheduler", "local:2"))
    parquet = {k: v for k, v in want.items() if k.endswith(".parquet")}
    _check_outputs(out, parquet)
    assert "(local:2, " in _summary(err)
    assert "5/5" in err  # the progress bar over the partitions


def test_dask_dataframe_on_the_cluster(dataset, cluster):
    import dask.dataframe as dd

    directory, want = dataset
    ddf = dd.read_parquet([str(directory / f"part-{k}.parquet") for k in range(2)])
    lazy = orient_dataframe(ddf, shape="rectangle")
    assert list(lazy.columns) == list(want["part-0.parquet"])
    got = cluster.client.compute(lazy).result(timeout=120)
    for k in range(2):
        part = got.iloc[k * N_ROWS : (k + 1) * N_ROWS]
        table = {c: part[c].tolist() for c in part.columns}
        assert_same_table(table, want[f"part-{k}.parquet"], f"partition {k}")


def test_a_bad_partition_costs_only_itself(dataset, tmp_path, capsys):
    directory, want = dataset
    mixed = tmp_path / "in"
    mixed.mkdir()
    for name in ("part-0.parquet", "part-1.parquet"):
        (mixed / name).write_bytes((directory / name).read_bytes())
    (mixed / "part-9.parquet").write_bytes(b"not parquet")
    (mixed / "part-8.csv").write_text("u1,v1\n1,2\n")
    (mixed / "notes.txt").write_text("not a partition")
    out = tmp_path / "out"
    assert main(["orient", "--batch", str(mixed), "--out", str(out), *SHAPE, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "4 partitions, 800 rows: " in err
    assert "error: 2 of 4 partitions not solved: part-8.csv: batch: missing column u2" in err
    assert sorted(p.name for p in out.iterdir()) == ["part-0.parquet", "part-1.parquet"]
    _check_outputs(out, {k: want[k] for k in ("part-0.parquet", "part-1.parquet")})


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--scheduler", "foo"], "--scheduler: expected tcp://HOST:PORT or local:N"),
        (["--scheduler", "local:0"], "(N from 1 to 256)"),
        (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler: no scheduler answers at"),
        (["--out", "{file}"], "is a file; a partitioned batch writes a directory"),
        (["--out", "{in}"], "--out: the directory of the input partitions"),
        (["--batch", "{in}/*.pq"], "--batch: no .parquet or .csv file in"),
        (["--out", "{tmp}/no/such"], "--out: no directory"),
    ],
)
def test_bad_options_are_one_line(dataset, tmp_path, capsys, monkeypatch, args, message):
    directory, _ = dataset
    monkeypatch.setattr(_tables, "CONNECT_TIMEOUT", 1)  # seconds: nothing listens on port 1
    (tmp_path / "file.csv").write_text("u1\n")
    names = {"file": tmp_path / "file.csv", "in": directory, "tmp": tmp_path}
    argv = {"--batch": str(directory), "--out": str(tmp_path / "out")}
    argv |= dict(zip(args[::2], (a.format(**names) for a in args[1::2]), strict=True))
    assert main(["orient", *(x for kv in argv.items() for x in kv)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert message in err, err


def test_csv_partitions_need_no_pyarrow(dataset, tmp_path, capsys, monkeypatch):
    directory, want = dataset
    name = f"part-{N_PARTS - 1}.csv"
    (tmp_path / "in").mkdir()
    for copy in ("a.csv", "b.csv"):
        (tmp_path / "in" / copy).write_bytes((directory / name).read_bytes())
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    out = tmp_path / "out"
    argv = ["orient", "--batch", str(tmp_path / "in"), "--out", str(out), *SHAPE, "--quiet"]
    assert main(argv) == 0, capsys.readouterr().err
    _check_outputs(out, {"a.csv": want[name], "b.csv": want[name]})


def test_without_distributed_the_scheduler_says_how_to_install_it(
    dataset, tmp_path, capsys, monkeypatch
):
    monkeypatch.setitem(sys.modules, "distributed", None)
    directory, _ = dataset
    argv = ["orient", "--batch", str(directory), "--out", str(tmp_path / "out")]
    assert main([*argv, "--scheduler", "local:2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert "--scheduler needs the extra: pip install 'photogeom[dask]'" in err
    assert not (tmp_path / "out").exists()  # refused before any work


def test_a_worker_killed_midway_loses_and_duplicates_no_row(cluster, tmp_path):
    """Six equal partitions (ids aside) of 3,000 rows; the worker that solves one when the
    first output appears is killed (SIGKILL): the scheduler runs its partition again on the
    other worker and every output is complete, equal to the single-process batch."""
    directory = tmp_path / "in"
    directory.mkdir()
    rows = 3_000
    base = partition_columns(7, rows, "x")
    for k in range(N_PARTS):
        pq.write_table(
            pa.table(base | {"id": [f"p{k}-{i}" for i in range(rows)]}),
            directory / f"part-{k}.parquet",
        )
    want = solve_table(
        read_table(str(directory / "part-0.parquet")), shape="rectangle", progress=False
    )
    pids = cluster.client.run(os.getpid)
    out = tmp_path / "out"
    argv = ["orient", "--batch", str(directory), "--out", str(out), *SHAPE, "--quiet"]
    proc = photogeom(*argv, "--scheduler", cluster.address)
    try:
        Cluster._wait(
            lambda: any(out.glob("*.parquet")) or proc.poll() is not None, "first output", 120
        )
        busy = {w: keys for w, keys in cluster.client.processing().items() if keys}
        assert busy and proc.poll() is None, "no partition left to interrupt"
        victim = next(iter(busy))
        os.kill(pids[victim], signal.SIGKILL)
        assert any("photogeom-orient-part-" in str(k) for k in busy[victim])
    finally:
        err = _finish(proc)
    summary = _summary(err)
    assert f"6 partitions, {6 * rows:,} rows: " in summary
    assert sorted(p.name for p in out.iterdir()) == [f"part-{k}.parquet" for k in range(N_PARTS)]
    for k in range(N_PARTS):
        table = read_output(out / f"part-{k}.parquet")
        assert table["id"] == [f"p{k}-{i}" for i in range(rows)]  # none lost, none twice
        assert_same_table(table, want | {"id": table["id"]}, f"part-{k}")
