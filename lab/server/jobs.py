"""One tab's longer actions (a sweep, an experiment, a PNG download): at most one of each at a
time, refused on the server while it runs whatever the browser's button says, and waited on with
the tab's progress bar."""

from __future__ import annotations

import math
import queue
import threading
from concurrent.futures import Future
from typing import Any


class SingleFlight:
    """An action that runs at most once at a time: a second request while it runs is refused."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._busy = False

    def try_start(self) -> bool:
        """Claim the action; False if it is already running (refuse the request)."""
        with self._lock:
            if self._busy:
                return False
            self._busy = True
            return True

    def finish(self) -> None:
        with self._lock:
            self._busy = False

    @property
    def busy(self) -> bool:
        with self._lock:
            return self._busy


class TabClosed(Exception):
    """Raised inside a long action when its tab has gone."""


def wait_with_progress(
    future: Future[Any], progress: Any, bar: Any, stop: threading.Event, poll_s: float = 0.1
) -> Any:
    """The future's result, moving ``bar`` (0–100) with the fractions put on ``progress``.

    Raises:
        TabClosed: ``stop`` was set first (the future is cancelled).
    """
    while not future.done():
        if stop.is_set():
            future.cancel()
            raise TabClosed
        drain_progress(progress, bar, poll_s)
    drain_progress(progress, bar, 0.0)
    return future.result()


def drain_progress(progress: Any, bar: Any, timeout_s: float) -> None:
    """Show the newest fraction waiting on ``progress`` (a queue), if any, on ``bar``."""
    latest = None
    try:
        latest = progress.get(timeout=timeout_s) if timeout_s > 0 else progress.get_nowait()
        while True:
            latest = progress.get_nowait()
    except queue.Empty:
        pass
    except (EOFError, OSError):  # the manager is gone (server stopping)
        return
    if isinstance(latest, (int, float)) and math.isfinite(latest):
        bar.value = 100.0 * min(max(float(latest), 0.0), 1.0)
