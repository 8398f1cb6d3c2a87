"""Shared test configuration: Agg for matplotlib, and how the browser tests find Chromium.

Browser tests use Debian's Chromium through Playwright's ``executable_path`` (Playwright's own
browser download is not available here). In CI (``CI`` set) a missing browser is a failure; on
a developer machine without Chromium the browser tests skip with a clear reason.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from typing import Any

import matplotlib
import pytest

matplotlib.use("Agg")

#: Software WebGL (SwiftShader): with --disable-gpu the 3D view stays blank.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
    "--disable-quic",
]


def chromium_path() -> str | None:
    """``ROBOT_LAB_CHROMIUM``, else ``chromium`` on PATH, else Debian's /usr/bin/chromium."""
    candidate = os.environ.get("ROBOT_LAB_CHROMIUM") or shutil.which("chromium")
    if candidate is None and os.path.exists("/usr/bin/chromium"):
        candidate = "/usr/bin/chromium"
    return candidate


def _missing(reason: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"browser tests must run in CI: {reason}", pytrace=False)
    pytest.skip(f"{reason} (install Debian's chromium and the test extra to run browser tests)")


@pytest.fixture(scope="module")
def server() -> Iterator[Any]:
    """A real lab server on a free loopback port, shared by one test module."""
    from lab.server.app import LabServer
    from lessons import LESSONS

    lab_server = LabServer(LESSONS, "pid_terms", host="127.0.0.1", port=0)
    yield lab_server
    lab_server.stop()


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    """A headless Chromium driven by Playwright."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("the playwright package is not installed")
    executable = chromium_path()
    if executable is None:
        _missing(
            "no Chromium found (looked for $ROBOT_LAB_CHROMIUM, chromium on PATH, /usr/bin/chromium)"
        )
    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(
            executable_path=executable, headless=True, args=CHROMIUM_ARGS
        )
        yield launched
        launched.close()


@pytest.fixture(scope="session")
def joint_model() -> Any:
    """assets/joint.xml, compiled once per test run (read only)."""
    from lab.sim import load_model

    return load_model("joint.xml")


@pytest.fixture(scope="session")
def arm_model() -> Any:
    """assets/arm2.xml, compiled once per test run (read only)."""
    from lab.sim import load_model

    return load_model("arm2.xml")
