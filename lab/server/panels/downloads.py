"""The downloads: the last report's run as CSV and its figure as PNG, with full file names.

Each file is saved at once under its whole name, as a browser saves any download. (viser's
other way, a link in a notification, cuts the name short: "pid_terms_run.csv (0.3M" in a
190 px box.)"""

from __future__ import annotations

import logging
from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any

import viser

from lab.lesson import Lesson
from lab.server.jobs import SingleFlight
from lab.server.report import RenderedReport, render_report_png

LOGGER = logging.getLogger("lab.server")

#: The download buttons.
CSV, PNG = "Data (CSV)", "Report (PNG)"


class DownloadsPanel:
    """Two buttons: the last run's trace and its report figure.

    Args:
        gui: The tab's GUI API (inside the downloads folder).
        client: The tab (the file goes to it).
        lesson: The lesson (its name names the files).
        last_report: ``() -> the newest report shown, or None``.
        executor: The render process (the PNG is drawn there).
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        client: viser.ClientHandle,
        lesson: Lesson[Any, Any],
        last_report: Callable[[], RenderedReport | None],
        executor: Executor,
    ) -> None:
        self._client = client
        self._lesson = lesson
        self._last_report = last_report
        self._executor = executor
        self._flight = SingleFlight()
        buttons = gui.add_button_group("Last run", options=(CSV, PNG))
        buttons.on_click(lambda event: self.download(event.target.value))

    def download(self, which: object) -> None:
        """Send the file (viser's thread pool); a PNG is refused while the last one is drawn."""
        report = self._last_report()
        if report is None:
            self._client.add_notification(
                "Nothing to download yet",
                "The first report is still being computed.",
                auto_close_seconds=4,
            )
            return
        if which == CSV:
            content = report.run.result.trace.to_csv().encode()
            self._client.send_file_download(
                f"{self._lesson.name}_run.csv", content, save_immediately=True
            )
        elif which == PNG and self._flight.try_start():
            try:
                png = self._executor.submit(render_report_png, self._lesson, report.run).result()
                self._client.send_file_download(
                    f"{self._lesson.name}_report.png", png, save_immediately=True
                )
            except Exception:  # a dead render process: tell the tab, keep it
                LOGGER.exception("the report PNG could not be drawn")
                self._client.add_notification(
                    "Could not draw the PNG", "Try again in a moment.", color="red"
                )
            finally:
                self._flight.finish()
