"""Fixtures of the export tests: the synthetic shots of :mod:`export.export_cases`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from export.export_cases import SHOTS, Shot, orient_result


@pytest.fixture(params=sorted(SHOTS))
def shot(request) -> Shot:
    return SHOTS[request.param]


@pytest.fixture
def result_file(shot, tmp_path) -> Path:
    """The shot's result JSON (focal length estimated from the rectangle) in a file."""
    path = tmp_path / f"{shot.name}_result.json"
    path.write_text(json.dumps(orient_result(shot)))
    return path
