"""The lab's Flask app as a test client, shared by the modules here that need the plain
app (the sheets of the registry, the photo tool's JSON API); a module that needs the demo
sheet defines its own ``client`` inside ``registry_with_demo``."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from photogeom.lab.app import create_app


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    yield create_app().server.test_client()
