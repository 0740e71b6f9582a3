"""Packaging: one version source, lower bounds, and a light install that runs ``orient``.

The light install (``pip install photogeom``: numpy, tqdm) is imitated without
building a virtual environment: the CLI runs in a subprocess whose ``sys.meta_path`` refuses
every module of the extras ``[lab]`` and ``[parquet]``. ``photogeom orient`` must work there,
and every lab command must say in one line how to install the extra (exit 2, no traceback).
"""

from __future__ import annotations

import json
import re
import subprocess
import tomllib
from pathlib import Path

import pytest

import photogeom
from light_install import run_light
from photogeom.cli import EXTRA_MODULES, extra_message

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())

BLOCKED = (*EXTRA_MODULES["lab"], *EXTRA_MODULES["parquet"], "werkzeug")


def light(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return run_light(args, BLOCKED, cwd)


def test_the_version_is_written_once():
    assert PYPROJECT["project"]["dynamic"] == ["version"]
    assert "version" not in PYPROJECT["project"]
    attr = PYPROJECT["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "photogeom.__version__"
    assert re.fullmatch(r"\d+\.\d+\.\d+", photogeom.__version__)


def test_dependencies_are_lower_bounds():
    project = PYPROJECT["project"]
    requirements = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        requirements += extra
    for req in requirements:
        if req.startswith("photogeom["):
            continue
        req = req.split(";")[0].strip()  # an environment marker may compare with ==
        assert "==" not in req, req
        if "<" in req:  # the one known break: lab.js uses plotly.js internals
            assert req == "plotly>=7.2,<7.3", req
    names = [re.split(r"[<>=\[]", r)[0] for r in project["dependencies"]]
    assert names == ["numpy", "tqdm"]  # scipy is in the extras (core.statistics)


def test_the_lock_file_pins_every_locked_distribution():
    lines = (ROOT / "requirements" / "lock.txt").read_text().splitlines()
    pins = [line for line in lines if line and not line.startswith("#")]
    assert pins, "requirements/lock.txt is empty"
    assert all(re.fullmatch(r"[A-Za-z0-9._-]+==[^=\s]+", p) for p in pins), pins
    locked = {p.split("==")[0].lower().replace("_", "-") for p in pins}
    assert {"numpy", "scipy", "tqdm", "dash", "plotly", "pyarrow", "pytest", "mkdocs"} <= locked
    assert "photogeom" not in locked


def test_orient_works_without_the_extras(tmp_path):
    run = light("orient", "examples/facade_known_focal.json")
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["distances"][0] == 1.0
    out = tmp_path / "results.csv"
    args = ("--batch", "examples/batch_facades.csv", "--out", str(out), "--shape", "rectangle")
    batch = light("orient", *args, "--quiet")
    assert batch.returncode == 0, batch.stderr
    assert "facade_known_focal" in out.read_text()


def test_parquet_without_the_extra_says_how_to_install_it(tmp_path):
    out = tmp_path / "results.parquet"
    run = light("orient", "--batch", "examples/batch_facades.csv", "--out", str(out), "--quiet")
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1, run.stderr
    assert "pip install 'photogeom[parquet]'" in run.stderr
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize(
    "argv",
    [
        "lab --help",
        "lab --port 0",
        "sheets",
        "sheets --json",
        "render cameras --out x.svg",
        "render --help",
        "animate perspective --param view_kappa --from 0 --to 1 --frames 2 --out x.gif",
    ],
)
def test_a_lab_command_without_the_extra_says_how_to_install_it(tmp_path, argv):
    run = light(*argv.split(), cwd=tmp_path)
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1, run.stderr
    assert "Traceback" not in run.stderr
    command = argv.split()[0]
    assert run.stderr.startswith(f"photogeom {command}: error: the lab needs the extra: ")
    assert "pip install 'photogeom[lab]'" in run.stderr
    assert not run.stdout and not list(tmp_path.iterdir())


def test_the_command_list_shows_without_the_extras():
    run = light("--help")
    assert run.returncode == 0, run.stderr
    for name in ("orient", "sheets", "render", "animate", "lab"):
        assert name in run.stdout


def test_the_message_names_the_extra_and_the_missing_module():
    assert extra_message("lab", "dash") == (
        "the lab needs the extra: pip install 'photogeom[lab]' (module dash is missing)"
    )
    assert extra_message("parquet", "pyarrow").startswith("Parquet I/O needs the extra: ")


def test_the_installed_metadata_carries_the_package_version():
    from importlib.metadata import version

    assert version("photogeom") == photogeom.__version__


def test_the_top_level_names_are_importable():
    assert sorted(photogeom.__all__) == sorted(set(photogeom.__all__))
    for name in photogeom.__all__:
        assert getattr(photogeom, name) is not None, name


def test_make_installs_from_the_lock_file():
    makefile = (ROOT / "Makefile").read_text()
    stamp = next(line for line in makefile.splitlines() if line.startswith("$(STAMP):"))
    assert "$(LOCK)" in stamp and "LOCK    := requirements/lock.txt" in makefile
    assert "pip install --quiet -c $(LOCK) -e '.[dev]'" in makefile


def test_pre_commit_runs_the_checks_of_make_lint():
    makefile = (ROOT / "Makefile").read_text()
    lint = makefile.split("\nlint:", 1)[1].split("\n\n", 1)[0]
    tools = [line.split()[0].removeprefix(".venv/bin/") for line in lint.splitlines()[1:]]
    assert tools == ["ruff", "ruff", "mypy", "lint-imports"]
    config = (ROOT / ".pre-commit-config.yaml").read_text()
    assert "repo: local" in config and "language: system" in config
    for entry in (".venv/bin/ruff check", ".venv/bin/ruff format --check", ".venv/bin/mypy"):
        assert f"entry: {entry}" in config
    assert "entry: .venv/bin/lint-imports" in config
