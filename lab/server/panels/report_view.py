"""The report: the image of a headless run of the current settings and the challenges it
passed, with a visible sign while a newer run is on its way."""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np
import viser

from lab.lesson import LessonRun
from lab.server.report import RenderedReport

#: The report image's label (benchmarks and tests find the image by it).
REPORT_IMAGE_LABEL = "report: a headless run of the current settings (⤢ below it: full size)"
#: The label while a newer report is being computed.
COMPUTING_LABEL = "report: computing the new settings…"
#: A blank image of the report's size (H, W, RGB).
BLANK_IMAGE = np.full((500, 800, 3), 255, dtype=np.uint8)


class ReportView:
    """The report image (right panel) and the challenges' text (left panel).

    Args:
        image_gui: Where the image goes (the report tab).
        challenges: The challenges' markdown handle (made by the controls panel).
    """

    def __init__(self, image_gui: viser.GuiApi, challenges: Any) -> None:
        self.image = image_gui.add_image(
            BLANK_IMAGE, label=REPORT_IMAGE_LABEL, format="jpeg", jpeg_quality=88
        )
        self.challenges = challenges
        self._lock = threading.Lock()
        self._last: RenderedReport | None = None
        self._latest_request_s = -math.inf

    @property
    def last(self) -> RenderedReport | None:
        """The newest report shown, or None before the first."""
        with self._lock:
            return self._last

    def requested(self) -> None:
        """New settings are about to be submitted: say so until their report lands."""
        with self._lock:
            self._latest_request_s = time.perf_counter()
        self.image.label = COMPUTING_LABEL

    def show(self, client: viser.ClientHandle, report: RenderedReport) -> None:
        """Show a finished report; the busy sign goes when it is the newest one asked for."""
        with self._lock:
            latest = report.requested_at_s >= self._latest_request_s
        with client.atomic():
            self.image.image = report.image
            self.challenges.content = challenges_markdown(report.run)
            if latest:
                self.image.label = REPORT_IMAGE_LABEL
        client.flush()  # do not wait for viser's next 1/60 s send window
        with self._lock:
            self._last = report

    def failed(self) -> None:
        """The newest request failed: the image shows the last good run."""
        self.image.label = REPORT_IMAGE_LABEL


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
