"""One tab cannot stall the others: a tab's long actions run at most one at a time, whatever
its browser sends (a disabled button's clicks included), and another tab's report still comes."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from concurrent.futures import Future
from typing import Any

import pytest
from helpers import wait_until

from lab.server.app import LabServer
from lab.server.protocol_client import ProtocolClient
from lessons import LESSONS


class CountingExecutor:
    """Wraps the server's executor: how many jobs of each function are running at most at once."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner
        self._lock = threading.Lock()
        self.running: dict[str, int] = {}
        self.most: dict[str, int] = {}
        self.submitted: dict[str, int] = {}

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        name = fn.__name__
        with self._lock:
            self.running[name] = self.running.get(name, 0) + 1
            self.most[name] = max(self.most.get(name, 0), self.running[name])
            self.submitted[name] = self.submitted.get(name, 0) + 1
        future = self._inner.submit(fn, *args, **kwargs)
        future.add_done_callback(lambda _: self._done(name))
        return future

    def _done(self, name: str) -> None:
        with self._lock:
            self.running[name] -= 1

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


@pytest.fixture
def two_tabs() -> Iterator[tuple[LabServer, CountingExecutor, Any, Any, Any, Any]]:
    server = LabServer(LESSONS, "pid_terms", port=0)
    counting = CountingExecutor(server.executor)
    server.executor = counting  # type: ignore[assignment]
    first, second = ProtocolClient(server.url), None
    try:
        wait_until(lambda: len(server.sessions) == 1, 30, "the first tab's session")
        (a,) = server.sessions.values()
        second = ProtocolClient(server.url)
        wait_until(lambda: len(server.sessions) == 2, 30, "the second tab's session")
        (b,) = (s for s in server.sessions.values() if s is not a)
        wait_until(lambda: a.stats.reports >= 1 and b.stats.reports >= 1, 60, "first reports")
        yield server, counting, first, a, second, b
    finally:
        first.close()
        if second is not None:
            second.close()
        server.executor = counting._inner  # type: ignore[assignment]  # stop() shuts it down
        server.stop()


def test_a_burst_of_png_clicks_renders_one_png_at_a_time_and_the_other_tab_still_gets_its_report(
    two_tabs,
) -> None:
    server, counting, first, a, second, b = two_tabs
    downloads = first.gui_uuid("Last run")
    for _ in range(64):
        first.click_button(downloads, "Report (PNG)")
    reports = b.stats.reports
    second.send_gui_value(second.gui_uuid("Kd"), 4.0)
    wait_until(lambda: b.stats.reports > reports, 60, "the other tab's report")
    wait_until(lambda: counting.running.get("render_report_png", 0) == 0, 60, "the PNGs")
    assert counting.most.get("render_report_png", 0) == 1, (
        f"one tab's PNGs should render one at a time, saw {counting.most} at once"
    )
    assert counting.submitted["render_report_png"] < 64, "clicks while busy are refused"


def test_clicks_on_a_running_sweep_do_not_start_another(two_tabs) -> None:
    server, counting, first, a, second, b = two_tabs
    first.send_gui_value(first.gui_uuid("points"), 3)
    wait_until(lambda: a.tab.sweep.points.value == 3, 10, "3 points")
    button = first.gui_uuid("Run sweep")
    for _ in range(5):
        first.send_gui_value(button, True)
    wait_until(lambda: "Done" in a.tab.sweep.status.content, 120, "the sweep to finish")
    assert counting.submitted.get("render_sweep") == 1, (
        f"five clicks while it ran should start one sweep, started {counting.submitted}"
    )
