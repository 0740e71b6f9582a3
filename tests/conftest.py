"""Fixtures shared by every test directory.

Tests are laid out like the package (``tests/parallelogram/test_step1.py`` tests
``photogeom.parallelogram._step1``); fixtures of one area live in that directory's
``conftest.py`` (the lab server and headless Chromium: ``tests/lab/conftest.py``), helper
modules shared by several directories at ``tests/`` (``pg_cases``, ``lab_support``). Nothing
here imports the lab, so the tests of the solver run without the extra ``[lab]``.
"""

from __future__ import annotations

from collections.abc import Generator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]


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
