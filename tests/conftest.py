"""Shared fixtures: one headless Chromium for every browser test of the session."""

from __future__ import annotations

import os

import pytest

from tests.helpers.report import browser_missing_reason, start_browser, stop_browser


@pytest.fixture(scope="session")
def browser():
    reason = browser_missing_reason()
    if reason and os.environ.get("STLAGC_REQUIRE_BROWSER"):
        pytest.fail(reason)  # CI: a browser test that silently skips proves nothing
    if reason:
        pytest.skip(reason)
    drv = start_browser()
    yield drv
    stop_browser(drv)
