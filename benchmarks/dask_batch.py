"""Partitioned batches on Dask: rows/s over 1 and 2 workers, and the cost of a partition.

Peer: the single-process batch, ``photogeom orient --batch DIR --out OUTDIR`` without
``--scheduler`` (the partitions one after another in this process), on the same Parquet
partitions in the same run. The Dask figures use a LocalCluster of N worker processes of
one thread each, as ``--scheduler local:N`` does; the cluster's start-up is timed apart
(once per run of the command) and the workers are warmed (photogeom imported) before the
timed runs. Every run calls the command's own partition task, ``solve_partition``: read,
solve, write atomically.

The overhead per partition is the time per partition of empty partitions (a header, no
row) and of tiny ones (one row): what a task costs beside its rows.

    python benchmarks/dask_batch.py [--rows 5000] [--partitions 8] [--no-refine]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from photogeom.cli.orient_command import solve_partition
from photogeom.core.camera import FrameCamera, photo_to_pixel
from photogeom.core.rotation import matrix_from_opk

PP = (640.0, 480.0)  # px
FOCAL = 1000.0  # px
RECT = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 3.0, 0.0], [0.0, 3.0, 0.0]])  # m


def write_partitions(directory: Path, n_parts: int, n_rows: int, seed: int = 1) -> list[Path]:
    """n_parts Parquet partitions of n_rows rectangles each (pixels, known focal length,
    object points of P1..P3)."""
    directory.mkdir(parents=True)
    paths = []
    for k in range(n_parts):
        rng = np.random.default_rng(seed + k)
        opk = rng.uniform(0.15, 0.6, (n_rows, 3)) * rng.choice([-1.0, 1.0], (n_rows, 3))
        opk[:, 2] = rng.uniform(-np.pi, np.pi, n_rows)
        R = matrix_from_opk(opk)
        X0 = RECT.mean(axis=0) + 10.0 * R[..., :, 2] + rng.uniform(-0.5, 0.5, (n_rows, 3))
        xy = FrameCamera(FOCAL, X0, R).project(RECT) + rng.normal(0, 0.5, (n_rows, 4, 2))
        uv = photo_to_pixel(xy, PP).reshape(n_rows, 8)
        cols = {f"{a}{i}": uv[:, 2 * i - 2 + j] for i in range(1, 5) for j, a in enumerate("uv")}
        cols |= {"u0": np.full(n_rows, PP[0]), "v0": np.full(n_rows, PP[1])}
        cols |= {"focal_length": np.full(n_rows, FOCAL), "sigma": np.full(n_rows, 0.5)}
        for i in range(1, 4):  # P4 unknown
            for a, axis in enumerate("XYZ"):
                cols[f"{axis}{i}"] = np.full(n_rows, RECT[i - 1, a])
        paths.append(directory / f"part-{k:04d}.parquet")
        pq.write_table(pa.table(cols), paths[-1])
    return paths


def pairs_of(paths: list[Path], out: Path) -> list[tuple[str, str]]:
    out.mkdir(exist_ok=True)
    return [(str(p), str(out / p.name)) for p in paths]


def run_here(pairs, options) -> float:
    start = time.perf_counter()
    for source, target in pairs:
        assert solve_partition(source, target, options).error is None
    return time.perf_counter() - start


def run_on(client, pairs, options) -> float:
    start = time.perf_counter()
    sources, targets = zip(*pairs, strict=True)
    futures = client.map(solve_partition, sources, targets, options=options, pure=False)
    assert all(r.error is None for r in client.gather(futures))
    return time.perf_counter() - start


def best(repeat: int, fn, *args) -> float:
    """The best of ``repeat`` runs of ``fn(*args)`` (each returns its own seconds)."""
    return min(fn(*args) for _ in range(repeat))


def measure_dask(n: int, work: dict, root: Path, options: dict, repeat: int) -> dict:
    """Best times of each dataset of ``work`` on a LocalCluster of n workers."""
    from distributed import Client, LocalCluster

    start = time.perf_counter()
    with (
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        Client(cluster) as client,
    ):
        up = time.perf_counter() - start
        run_on(client, pairs_of(work["big"][:n], root / "warm"), options)  # imports
        times = {
            k: best(repeat, run_on, client, pairs_of(p, root / f"d{n}-{k}"), options)
            for k, p in work.items()
        }
    print(f"LocalCluster of {n} worker(s): started in {up:.1f} s (once per command)")
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=5_000, help="rows per partition")
    parser.add_argument("--partitions", type=int, default=8)
    parser.add_argument("--no-refine", action="store_true")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    options = {"shape": "rectangle", "frame": "pixel", "alpha": 0.05, "refine": not args.no_refine}
    warnings.simplefilter("ignore")
    cores = len(os.sched_getaffinity(0))
    print(f"cores: {cores} usable of {os.cpu_count()}; load average before: {os.getloadavg()}")
    n_rows = args.rows * args.partitions
    refine = "refined" if options["refine"] else "direct solution"
    print(f"data: {args.partitions} Parquet partitions x {args.rows:,} rows ({refine})")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        work = {
            "big": write_partitions(root / "big", args.partitions, args.rows),
            "empty": write_partitions(root / "empty", 40, 0),
            "tiny": write_partitions(root / "tiny", 40, 1),
        }
        run_here(pairs_of(work["big"][:1], root / "warm"), options)  # this process warmed
        figures = {
            "single process": {
                k: best(args.repeat, run_here, pairs_of(p, root / f"h-{k}"), options)
                for k, p in work.items()
            }
        }
        for n in (1, 2):
            figures[f"dask, {n} worker{'s' * (n > 1)}"] = measure_dask(
                n, work, root, options, args.repeat
            )
    peer = figures["single process"]["big"]
    print(f"\n{'':16} {'rows/s':>10} {'x peer':>7} {'s/empty part':>13} {'s/1-row part':>13}")
    for name, t in figures.items():
        print(
            f"{name:16} {n_rows / t['big']:10,.0f} {peer / t['big']:7.2f} "
            f"{t['empty'] / 40:13.4f} {t['tiny'] / 40:13.4f}"
        )
    print(f"peer: the single-process batch (no --scheduler); load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
