"""Server time of every lab sheet's frame (issue 14, goal 1, the server half).

For each sheet, ``draw_frame`` (parse the query, draw, build the JSON payload of
``/api/frame``) is timed on this code and on the peer: the same code with the sheets,
the scenes and ``lab/drawing.py`` of commit ``PEER_COMMIT`` (before the speed-ups of
issue 14), so that the library, the renderer and the inputs are the same and only the
sheets differ. Two figures per sheet:

- *default*: the default frame drawn again and again (what a cache of the default frame
  would see);
- *moving*: the sheet's selected parameter (the one the lab selects first) stepped by one
  increment every frame, as while a key is held: no frame repeats, so only what the
  sheet keeps of what did not move helps.

The cameras sheet (the class benchmark's, ``benchmarks/lab_load.py``) is timed moving
each of ``CAMERAS_HELD`` too, with every parameter in the query as the lab sends it (rows
"cameras <parameter>").

Each figure is the median of ``FRAMES`` frames in CPU time of the drawing thread (the
machine is shared: wall time counts the other processes' turns too; it is printed
beside); each tree runs ``ROUNDS`` times in fresh processes, alternating, and the best
round counts. One core (a frame is drawn by one thread). Goal: every sheet <= 8 ms, the
light sheets (``LIGHT``) <= 3 ms, moving. Payload kB are those of the moving frames.

``python benchmarks/lab_frames.py [--src DIR] [--peer COMMIT]``: DIR is another ``src/``
tree to time (and to build the peer from), e.g. an export of a commit while the checkout
is mid-edit; COMMIT another peer (e.g. the start of a session), default PEER_COMMIT.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: The sheets before issue 14's speed-ups.
PEER_COMMIT = "484bcf8"
#: What the peer tree takes from PEER_COMMIT (the rest is today's code).
PEER_PATHS = (
    "src/photogeom/lab/sheets",
    "src/photogeom/lab/scenes",
    "src/photogeom/lab/drawing.py",
)
FRAMES = 15
ROUNDS = 3
GOAL_MS = 8.0
LIGHT_GOAL_MS = 3.0
LIGHT = ("perspective", "grid_transform", "laser", "geocentric")
#: The cameras sheet's parameters timed moving with a full query (the class benchmark's
#: held parameters, a focal length and the view's distance).
CAMERAS_HELD = ("cam1_omega", "cam2_kappa", "cam1_c", "view_kappa", "view_distance")


def _worker() -> None:
    """In a fresh process: the figures of every sheet of the imported photogeom, as JSON."""
    from photogeom.lab.app.server import draw_frame
    from photogeom.lab.app.state import default_selection
    from photogeom.lab.sheets import all_sheets

    def median_ms(frames: list[dict[str, str]], sheet: object) -> tuple[float, float, float]:
        cpu, wall, size = [], [], []
        for query in frames:
            w0, c0 = time.perf_counter(), time.thread_time()
            body = draw_frame(sheet, query)  # type: ignore[arg-type]
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - w0)
            size.append(len(body))
        return statistics.median(cpu) * 1e3, statistics.median(wall) * 1e3, statistics.mean(size)

    out: dict[str, object] = {}
    for sheet in all_sheets():
        name = default_selection(sheet)
        parameter = sheet.parameter(name)
        try:
            draw_frame(sheet, {})  # the first call: imports, data sets, caches of constants
        except Exception as exc:  # a sheet broken in this tree: say so, time the others
            out[sheet.name] = {"error": f"{type(exc).__name__}: {exc}"[:120]}
            continue
        default = median_ms([{}] * FRAMES, sheet)
        value, moving_frames = parameter.default, []
        for _ in range(FRAMES):
            value = parameter.step(float(value), 1.0)  # type: ignore[arg-type]
            moving_frames.append({name: repr(value)})
        moving = median_ms(moving_frames, sheet)
        out[sheet.name] = {"selected": name, "default": default, "moving": moving}
        if sheet.name == "cameras":
            out.update(_held_cameras(sheet, median_ms))
    print(json.dumps(out))


def _held_cameras(sheet: Any, median_ms: Any) -> dict[str, object]:
    """The cameras sheet moving each of CAMERAS_HELD, every parameter in the query."""
    full = {p.name: str(p.default).lower() for p in sheet.parameters}
    out: dict[str, object] = {}
    for name in CAMERAS_HELD:
        parameter = sheet.parameter(name)
        frames = []
        for k in range(FRAMES):
            value = parameter.step(float(parameter.default), k + 0.5)
            frames.append({**full, name: repr(value)})
        default = median_ms([full] * FRAMES, sheet)
        out[f"cameras {name}"] = {
            "selected": name,
            "default": default,
            "moving": median_ms(frames, sheet),
        }
    return out


def _peer_tree(where: Path, today: Path, commit: str) -> Path:
    """The src/ tree ``today`` with the PEER_PATHS of ``commit``; returns its copy."""
    src = where / "src"
    shutil.copytree(today, src, ignore=shutil.ignore_patterns("__pycache__"))
    for path in PEER_PATHS:
        target = where / path
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", commit, *PEER_PATHS],
        check=True,
        capture_output=True,
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    return src


def _run(src: Path) -> dict[str, dict[str, object]]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    done = subprocess.run(
        [sys.executable, __file__, "--worker"], env=env, check=True, capture_output=True
    )
    return json.loads(done.stdout)  # type: ignore[no-any-return]


def _best(rounds: list[dict[str, dict[str, object]]]) -> dict[str, dict[str, list[float]]]:
    best: dict[str, dict[str, list[float]]] = {}
    for figures in rounds:
        for sheet, f in figures.items():
            if "error" in f:
                print(f"{sheet}: not timed, {f['error']}")
                continue
            b = best.setdefault(sheet, {"selected": f["selected"]})  # type: ignore[dict-item]
            for kind in ("default", "moving"):
                values = list(f[kind])  # type: ignore[call-overload]
                if kind not in b or values[0] < b[kind][0]:
                    b[kind] = values
    return best


def main(today: Path, commit: str = PEER_COMMIT) -> int:
    with tempfile.TemporaryDirectory(prefix="photogeom-peer-") as tmp:
        peer_src = _peer_tree(Path(tmp), today, commit)
        peer_rounds, now_rounds = [], []
        for _ in range(ROUNDS):
            peer_rounds.append(_run(peer_src))
            now_rounds.append(_run(today))
    peer, now = _best(peer_rounds), _best(now_rounds)
    load = os.getloadavg()
    print(
        f"lab frames, server side: draw_frame median of {FRAMES} frames, CPU ms of the "
        f"drawing thread (wall ms in brackets), best of {ROUNDS} rounds; one core; "
        f"{os.cpu_count()} cores on the machine, load average {load[0]:.2f} {load[1]:.2f}"
    )
    print(f"peer: the sheets, scenes and drawing.py of {commit}, everything else today's")
    head = f"{'sheet':<17} {'selected':<13} {'default peer/now':>22} {'moving peer/now':>30}"
    print(head + f" {'ratio':>6} {'kB peer/now':>14}  goal")
    misses = 0
    for sheet, n in now.items():
        p = peer.get(sheet)
        if p is None:
            continue
        goal = LIGHT_GOAL_MS if sheet in LIGHT else GOAL_MS
        pm, nm = p["moving"], n["moving"]
        verdict = "PASS" if nm[0] <= goal else "MISS"
        misses += verdict == "MISS"
        label = sheet.split()[0] + "*" if " " in sheet else sheet
        print(
            f"{label:<17} {n['selected']!s:<13} "
            f"{p['default'][0]:6.1f} / {n['default'][0]:5.1f} ms     "
            f"{pm[0]:6.1f} ({pm[1]:5.1f}) / {nm[0]:5.1f} ({nm[1]:5.1f}) ms "
            f"{pm[0] / nm[0]:5.1f}x {pm[2] / 1e3:6.1f}/{nm[2] / 1e3:5.1f}  "
            f"<= {goal:g} ms {verdict}"
        )
    print("cameras*: every parameter in the query, as the lab sends it")
    print(f"{misses} sheet(s) over their goal while a key is held")
    return 0


if __name__ == "__main__":
    if sys.argv[1:] == ["--worker"]:
        _worker()
    else:
        options = dict(zip(sys.argv[1::2], sys.argv[2::2], strict=False))
        if set(options) - {"--src", "--peer"} or len(sys.argv) % 2 == 0:
            sys.exit("usage: python benchmarks/lab_frames.py [--src DIR] [--peer COMMIT]")
        src = Path(options["--src"]).resolve() if "--src" in options else ROOT / "src"
        sys.exit(main(src, options.get("--peer", PEER_COMMIT)))
