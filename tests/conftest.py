"""Fixtures shared by every test directory.

Tests are laid out like the package (``tests/parallelogram/test_step1.py`` tests
``photogeom.parallelogram._step1``); fixtures of one area live in that directory's
``conftest.py`` (the lab server and headless Chromium: ``tests/lab/conftest.py``), helper
modules shared by several directories at ``tests/`` (``pg_cases``, ``lab_support``). Nothing
here imports the lab, so the tests of the solver run without the extra ``[lab]``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def project_root() -> Path:
    """The checkout's root directory (``pyproject.toml``, ``README.md``, ``examples/``)."""
    return ROOT
