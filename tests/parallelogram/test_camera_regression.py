"""orient_camera's outputs against those recorded before its speed work (issue 12: the
photo tool's solve in a few milliseconds): every number of every output of the two
examples, the photo tool's default measurement and noisy cases of test_camera / test_axes,
to 1e-10 of the largest magnitude of its array (a scalar: of itself), the texts exactly.

The reference (test_camera_regression.json, inputs and outputs) was written by the code of
commit 99045ea; ``iterations`` is left out (stopping on the step size may change it)."""

import copy
import json
import math
import pathlib
from typing import Any

import numpy as np
import pytest

from photogeom.errors import InputError
from photogeom.parallelogram._camera import (
    camera_problem_from_json,
    camera_problem_of_json,
    orient_camera,
    orient_camera_problem,
)

REFERENCE = json.loads(
    (pathlib.Path(__file__).with_name("test_camera_regression.json")).read_text()
)
REL = 1e-10
ABS = 1e-12  # a value that is rounding noise about zero (a residual of noise-free input)


def _numbers(value: Any) -> bool:
    return isinstance(value, list) and all(
        (isinstance(v, (int, float)) and not isinstance(v, bool)) or _numbers(v) for v in value
    )


def _compare(new: Any, old: Any, where: str, bad: list[str]) -> None:
    if isinstance(old, dict):
        if set(new) != set(old):
            bad.append(f"{where}: keys {sorted(set(new) ^ set(old))} differ")
            return
        for key in old:
            if key != "iterations":
                _compare(new[key], old[key], f"{where}.{key}", bad)
    elif (isinstance(old, float) or _numbers(old)) and old != []:
        a, b = np.asarray(new, float), np.asarray(old, float)
        if a.shape != b.shape:
            bad.append(f"{where}: shape {a.shape} != {b.shape}")
            return
        tol = REL * float(np.max(np.abs(b))) + ABS
        err = float(np.max(np.abs(a - b)))
        if not err <= tol:
            bad.append(f"{where}: off by {err:.3g} (allowed {tol:.3g})")
    elif isinstance(old, list):
        if len(new) != len(old):
            bad.append(f"{where}: {len(new)} entries, not {len(old)}")
            return
        for i, (n, o) in enumerate(zip(new, old, strict=True)):
            _compare(n, o, f"{where}[{i}]", bad)
    elif new != old:
        bad.append(f"{where}: {new!r} != {old!r}")


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_outputs_are_those_recorded_before_the_speed_work(name):
    case = REFERENCE[name]
    res = orient_camera(**camera_problem_from_json(copy.deepcopy(case["input"])))
    bad: list[str] = []
    _compare(json.loads(json.dumps(res.to_json())), case["output"], name, bad)
    assert not bad, "\n".join(bad[:20])


def test_the_comparison_can_fail():
    case = REFERENCE["camera_two_rectangles"]
    out = copy.deepcopy(case["output"])
    c = out["camera"]["focal_length"]
    out["camera"]["focal_length"] = c * (1 + 3 * REL)
    bad: list[str] = []
    _compare(case["output"], out, "x", bad)
    assert bad and "focal_length" in bad[0]
    assert math.isclose(c, 1500.0, rel_tol=1e-9)


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_one_parse_gives_what_two_give(name):
    """The photo tool's path (the JSON parsed once, then solved) gives every output of
    ``orient_camera(**camera_problem_from_json(doc))`` exactly."""
    doc = REFERENCE[name]["input"]
    twice = orient_camera(**camera_problem_from_json(copy.deepcopy(doc))).to_json()
    once = orient_camera_problem(camera_problem_of_json(copy.deepcopy(doc))).to_json()
    assert json.dumps(once, sort_keys=True) == json.dumps(twice, sort_keys=True)


@pytest.mark.parametrize(
    "doc",
    [
        [],
        {"colour": 1, "parallelograms": []},
        {"frame": "pixel"},
        {"axis_lines": {"x": [[0, 0, 9, 1]]}},
        {"axis_lines": {"x": [[0, 0, 9, 1]] * 2, "y": [[0, 0, 1, 9]] * 2}, "sigma": -1},
    ],
)
def test_one_parse_refuses_what_two_refuse(doc):
    with pytest.raises(InputError) as twice:
        camera_problem_from_json(copy.deepcopy(doc))
    with pytest.raises(InputError) as once:
        camera_problem_of_json(copy.deepcopy(doc))
    assert str(once.value) == str(twice.value)
