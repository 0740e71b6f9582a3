"""Fixtures shared by every test directory.

Tests are laid out like the package (``tests/parallelogram/test_step1.py`` tests
``photogeom.parallelogram._step1``); fixtures of one area live in that directory's
``conftest.py`` (the lab server and headless Chromium: ``tests/lab/conftest.py``), helper
modules shared by several directories at ``tests/`` (``pg_cases``, ``lab_support``). Nothing
here imports the lab, so the tests of the solver run without the extra ``[lab]``.
"""

from __future__ import annotations

import os
from collections.abc import Generator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Hypothesis profiles. ``make test`` (and so CI) draws the same examples on every run
#: ("repeatable": a red run can be run again and is red again, and a commit that passed
#: passes on a clean clone); ``make fuzz`` explores with fresh random examples ("explore",
#: ``PHOTOGEOM_HYPOTHESIS_PROFILE=explore``), which is where new falsifying examples are
#: found and then pinned with ``@example``.
HYPOTHESIS_PROFILE = os.environ.get("PHOTOGEOM_HYPOTHESIS_PROFILE", "repeatable")

try:
    from hypothesis import settings as _hypothesis_settings
except ImportError:  # the light install's tests run without the dev extra
    pass
else:
    _hypothesis_settings.register_profile("repeatable", derandomize=True, print_blob=True)
    _hypothesis_settings.register_profile("explore", derandomize=False, print_blob=True)
    _hypothesis_settings.load_profile(HYPOTHESIS_PROFILE)


@pytest.hookimpl(wrapper=True)
def pytest_collect_file(file_path: Path, parent: Any) -> Generator[None, list[Any], list[Any]]:
    """Doctests are collected from src/photogeom only, not from the test files.

    ``--doctest-modules`` (pyproject.toml) would otherwise import the helper modules
    (``pg_cases``, ``lab_support``) a second time under another name.
    """
    collectors = yield
    return [c for c in collectors if type(c).__name__ != "DoctestModule"]


@pytest.fixture(scope="session")
def project_root() -> Path:
    """The checkout's root directory (``pyproject.toml``, ``README.md``, ``examples/``)."""
    return ROOT
