"""The lab's fixtures: the lab served in a thread, and headless Chromium driven by Playwright.

The lab runs on werkzeug (``photogeom.lab.app.serving``) on a free port of 127.0.0.1, one
server per test module, shut down at its end. The browser is Debian's Chromium
(``apt-get install chromium``), one per session; when it is missing, the browser tests fail with a
message that says how to install it (nothing is skipped silently). Browser tests carry
``@pytest.mark.browser``.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator
from typing import Any

import pytest

from lab_support import SHOTS
from photogeom.lab.app.chromium import CHROMIUM, CHROMIUM_ARGS


class LabServer:
    """A running lab: ``url`` is its base address (no trailing slash)."""

    def __init__(self) -> None:
        from photogeom.lab.app import create_app
        from photogeom.lab.app.serving import make_lab_server

        self.app = create_app()
        self.server = make_lab_server("127.0.0.1", 0, self.app.server, quiet=True)
        self.url = f"http://127.0.0.1:{self.server.port}"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self) -> LabServer:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(timeout=10)


@pytest.fixture(scope="module")
def lab_server() -> Iterator[LabServer]:
    """The lab, with the real sheets and the tests' demo sheet, served in a thread.

    Module-scoped, so that the demo sheet is in the registry only while the module that
    asked for the server runs (other tests see the real sheets alone).
    """
    from lab_support import registry_with_demo

    with registry_with_demo(), LabServer() as server:
        yield server


def launch_chromium(playwright: Any) -> Any:
    """Headless Debian Chromium with the lab's arguments (``CHROMIUM_ARGS``)."""
    if not os.access(CHROMIUM, os.X_OK):
        pytest.fail(
            f"Chromium is missing at {CHROMIUM}: install it with "
            "'apt-get install chromium' (make test does this)",
            pytrace=False,
        )
    return playwright.chromium.launch(
        executable_path=CHROMIUM, args=list(CHROMIUM_ARGS), headless=True
    )


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    """One headless Chromium for the whole session."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        chromium = launch_chromium(pw)
        try:
            yield chromium
        finally:
            chromium.close()


@pytest.fixture(scope="session")
def browser_context(browser: Any) -> Iterator[Any]:
    """One context (1400 x 1000, downloads allowed) whose cache the pages share."""
    context = browser.new_context(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
    try:
        yield context
    finally:
        context.close()


@pytest.fixture
def page(browser_context: Any) -> Iterator[Any]:
    """A fresh page that records console errors.

    ``page.console_errors`` lists console errors and uncaught exceptions.
    """
    pg = browser_context.new_page()
    errors: list[str] = []
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda exc: errors.append(f"uncaught: {exc}"))
    pg.console_errors = errors
    SHOTS.mkdir(parents=True, exist_ok=True)
    try:
        yield pg
    finally:
        pg.close()
