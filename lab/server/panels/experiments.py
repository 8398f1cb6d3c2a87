"""The experiments tab: each of a lesson's one-button experiments (a relay test, a chirp) with
its description, button, progress bar, result text and figure."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import viser

from lab.errors import LabError
from lab.lesson import Experiment
from lab.server.jobs import SingleFlight, TabClosed, wait_with_progress
from lab.server.panels.context import TabContext
from lab.server.panels.report_view import BLANK_IMAGE
from lab.server.report import run_experiment

LOGGER = logging.getLogger("lab.server")


@dataclass
class ExperimentWidgets:
    """One experiment's widgets."""

    button: Any
    progress: Any
    result: Any
    image: Any
    flight: SingleFlight


class ExperimentsPanel:
    """Every experiment of a lesson, in folders (the first open).

    Args:
        gui: The tab's GUI API (inside the experiments tab).
        context: The tab, its lesson, its parameters and the render process.
        read_only: A tab that follows another's session: its buttons are greyed out and run
            nothing (it shows the followed tab's results, see :mod:`lab.server.follower`).
    """

    def __init__(self, gui: viser.GuiApi, context: TabContext, read_only: bool = False) -> None:
        self._read_only = read_only
        lesson = self._lesson = context.lesson
        self._params = context.params
        self._executor = context.executor
        self._progress_queues = context.progress_queues
        self._stop = context.stop
        self._text_scale = context.text_scale
        #: name → the summary of its last run (JSON-ready).
        self.results: dict[str, dict[str, Any]] = {}
        self.widgets: dict[str, ExperimentWidgets] = {}
        for index, experiment in enumerate(lesson.experiments):
            with gui.add_folder(experiment.title, expand_by_default=index == 0):
                self.widgets[experiment.name] = self._add(gui, experiment)

    def _add(self, gui: viser.GuiApi, experiment: Experiment[Any]) -> ExperimentWidgets:
        gui.add_markdown(experiment.description)
        button = gui.add_button(f"Run: {experiment.title}", icon=viser.Icon.PLAYER_PLAY)
        widgets = ExperimentWidgets(
            button=button,
            progress=gui.add_progress_bar(0.0, animated=False),
            result=gui.add_markdown(""),
            image=gui.add_image(BLANK_IMAGE, format="jpeg", visible=False),
            flight=SingleFlight(),
        )
        if self._read_only:
            button.disabled = True
        else:
            button.on_click(lambda _: self.run(experiment.name))
        return widgets

    def run(self, name: str) -> None:
        """Run an experiment (viser's thread pool; the work is done in the render process).
        Refused while the same experiment runs."""
        widgets = self.widgets.get(name)
        if widgets is None or not widgets.flight.try_start():
            return
        widgets.button.disabled = True
        widgets.progress.value = 0.0
        widgets.result.content = "Running…"
        progress = self._progress_queues.new_queue()
        try:
            future = self._executor.submit(
                run_experiment, self._lesson, name, self._params(), progress, self._text_scale
            )
            summary, markdown, image = wait_with_progress(
                future, progress, widgets.progress, self._stop
            )
            widgets.progress.value = 100.0
            widgets.image.image = image
            widgets.image.visible = True
            widgets.result.content = markdown
            self.results[name] = summary
        except TabClosed:
            return
        except LabError as error:
            widgets.result.content = f"**Could not run it:** {error}"
        except Exception:  # a bug or a dead render process: say so, keep the tab
            LOGGER.exception("experiment %s failed", name)
            widgets.result.content = "**Could not run it** (see the server log); try again."
        finally:
            if not self._stop.is_set():  # a closed tab's widgets are gone
                widgets.button.disabled = False
            widgets.flight.finish()
