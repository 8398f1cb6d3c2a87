"""The report: the image of a headless run of the current settings and the challenges it
passed, with a visible sign while a newer run is on its way."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any

import numpy as np
import viser

from lab.lesson import Lesson, LessonRun
from lab.server.report import RenderedReport, ReportWorker
from lab.server.widgets import UpdateGate

#: The report image's label (benchmarks and tests find the image by it).
REPORT_IMAGE_LABEL = "report: a headless run of the current settings (⤢ below it: full size)"
#: The label while a newer report is being computed.
COMPUTING_LABEL = "report: computing the new settings…"
#: A blank image of the report's size (H, W, RGB).
BLANK_IMAGE = np.full((500, 800, 3), 255, dtype=np.uint8)


class ReportView:
    """A lesson's report: the tab's report image (kept across lessons, see
    :mod:`lab.server.frame`) and the lesson's challenges' text (left panel).

    Args:
        client: The tab.
        image: The report image; it is blanked for this lesson.
        challenges: The challenges' markdown handle (made by the controls panel).
    """

    def __init__(self, client: viser.ClientHandle, image: Any, challenges: Any) -> None:
        self._client = client
        self.image = image
        self.challenges = challenges
        self._lock = threading.Lock()
        self._gate = UpdateGate()
        self._last: RenderedReport | None = None
        self._latest_request_s = -math.inf
        image.image = BLANK_IMAGE

    @property
    def last(self) -> RenderedReport | None:
        """The newest report shown, or None before the first."""
        with self._lock:
            return self._last

    def requested(self) -> None:
        """New settings are about to be submitted: say so until their report lands."""
        with self._gate.update() as is_open:
            if not is_open:
                return
            with self._lock:
                self._latest_request_s = time.perf_counter()
            self.image.label = COMPUTING_LABEL

    def show(self, report: RenderedReport) -> None:
        """Show a finished report; the busy sign goes when it is the newest one asked for."""
        with self._gate.update() as is_open:
            if not is_open:
                return
            with self._lock:
                latest = report.requested_at_s >= self._latest_request_s
            with self._client.atomic():
                self.image.image = report.image
                self.challenges.content = challenges_markdown(report.run)
                if latest:
                    self.image.label = REPORT_IMAGE_LABEL
            self._client.flush()  # do not wait for viser's next 1/60 s send window
            with self._lock:
                self._last = report

    def failed(self) -> None:
        """The newest request failed: the image shows the last good run."""
        with self._gate.update() as is_open:
            if is_open:
                self.image.label = REPORT_IMAGE_LABEL

    def close(self) -> None:
        """The lesson is going: nothing more is shown (the image stays for the next one)."""
        self._gate.close()

    # -- its worker ---------------------------------------------------------------------------

    def start(
        self,
        lesson: Lesson[Any, Any],
        executor: Executor,
        client: viser.ClientHandle,
        stats: Any,
        stop: threading.Event,
        then: Callable[[RenderedReport], None] | None = None,
        text_scale: float = 1.0,
    ) -> None:
        """Start the tab's :class:`ReportWorker`; each report lands here (counted in ``stats``:
        ``reports``, ``last_report_latency_s``, ``report_latencies_s``, then handed to
        ``then``) until ``stop`` is set. ``text_scale``: the report's text size against the
        normal one (the projector layout's)."""

        def on_report(report: RenderedReport) -> None:
            if stop.is_set():
                return
            self.show(report)
            latency = time.perf_counter() - report.requested_at_s
            stats.reports += 1
            stats.last_report_latency_s = latency
            stats.report_latencies_s.append(latency)
            if then is not None:
                then(report)

        def on_error(message: str) -> None:
            self.failed()
            client.add_notification(
                "Could not run the lesson", message, color="red", auto_close_seconds=8
            )

        self.worker = ReportWorker(lesson, executor, on_report, on_error, text_scale)

    def submit(self, params: Any) -> None:
        """Ask for the report of ``params`` (the newest request wins)."""
        self.requested()
        self.worker.submit(params)


def challenges_markdown(run: LessonRun[Any, Any] | None) -> str:
    """Each challenge's outcome on ``run`` (or "Measuring…" before the first run)."""
    if run is None:
        return "Measuring…"
    lines = []
    for challenge in run.challenges:
        mark = "**PASS**" if challenge.passed else "not yet"
        lines.append(f"{mark} · **{challenge.title}**: {challenge.spec}")
    if run.diverged and run.result.divergence is not None:
        lines.append(f"**The headless run diverged:** {run.result.divergence.reason}.")
    return "\n\n".join(lines)
