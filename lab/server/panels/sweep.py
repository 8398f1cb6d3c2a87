"""The sweep tab: one parameter varied over a range, the others as set, each run measured on
the simulation (the gain-effects table, measured). The runs are :func:`lab.lesson.sweep`, in the
render process, with a real progress bar."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import viser

from lab.errors import LabError
from lab.parameters import ParamSpec, coerce_value
from lab.server.jobs import SingleFlight, TabClosed, wait_with_progress
from lab.server.panels.context import TabContext
from lab.server.panels.report_view import BLANK_IMAGE
from lab.server.report import render_sweep

LOGGER = logging.getLogger("lab.server")

#: How many runs a sweep may have.
POINTS_SPEC = ParamSpec("points", "points", "float", 6, low=3, high=12, step=1)


class SweepPanel:
    """The sweep controls, its progress bar and its figure.

    Args:
        gui: The tab's GUI API (inside the sweep tab).
        context: The tab, its lesson, its parameters and the render process.
    """

    def __init__(self, gui: viser.GuiApi, context: TabContext) -> None:
        lesson = self._lesson = context.lesson
        self._params = context.params
        self._executor = context.executor
        self._progress_queues = context.progress_queues
        self._text_scale = context.text_scale
        self._stop = context.stop
        self._flight = SingleFlight()
        self._ranges = {entry.parameter: entry for entry in lesson.sweep_ranges()}
        if not self._ranges:
            gui.add_markdown("This lesson has no sweep.")
            return
        gui.add_markdown(
            "Vary one parameter over a range, the others as set, and measure each run on the "
            "simulation: the gain-effects table, measured."
        )
        names = tuple(self._ranges)
        self.parameter = gui.add_dropdown("parameter", options=names, initial_value=names[0])
        self.low = gui.add_number("from", initial_value=0.0)
        self.high = gui.add_number("to", initial_value=1.0)
        self.points = gui.add_slider("points", min=3, max=12, step=1, initial_value=6)
        self.button = gui.add_button("Run sweep", icon=viser.Icon.PLAYER_PLAY)
        self.progress = gui.add_progress_bar(0.0, animated=False)
        self.status = gui.add_markdown("")
        self.image = gui.add_image(BLANK_IMAGE, format="jpeg")
        self._spec: ParamSpec | None = None
        self._on_parameter(names[0])
        self.parameter.on_update(lambda event: self._on_parameter(event.target.value))
        self.button.on_click(lambda _: self.run())

    def _on_parameter(self, name: object) -> None:
        if not (isinstance(name, str) and name in self._ranges):
            return
        try:
            self._spec = self._show_range(name)
        except LabError as error:  # e.g. a parameter that is not a number: no sweep of it
            self._spec = None
            self.status.content = f"**No sweep of {name}:** {error}"

    def _show_range(self, name: str) -> ParamSpec:
        """Put the sweep's default range for ``name`` into the boxes; return its spec."""
        spec, low, high = self._ranges[name].resolved(self._lesson.params_type)
        unit = f" [{spec.unit}]" if spec.unit else ""
        self.low.label, self.high.label = f"from{unit}", f"to{unit}"
        self.low.value, self.high.value = low, high
        self.points.value = self._ranges[name].points
        return spec

    def run(self) -> None:
        """Run the sweep now (viser's thread pool); refused while one runs."""
        if not self._ranges or not self._flight.try_start():
            return
        try:
            self.button.disabled = True
            self._run()
        except TabClosed:
            return
        finally:
            if not self._stop.is_set():  # a closed tab's widgets are gone
                self.button.disabled = False
            self._flight.finish()

    def _run(self) -> None:
        spec = self._spec
        if spec is None:
            return  # the status already says why
        low, high = coerce_value(spec, self.low.value), coerce_value(spec, self.high.value)
        points = coerce_value(POINTS_SPEC, self.points.value)
        if low is None or high is None or points is None or not low < high:
            self.status.content = (
                f"**From** must be below **to**, both within {spec.range_text} "
                f"(got {self.low.value!r} … {self.high.value!r})."
            )
            return
        self.low.value, self.high.value = low, high
        values = np.linspace(low, high, int(points)).tolist()
        self.status.content = f"Running {len(values)} simulations of {spec.display_label}…"
        self.progress.value = 0.0
        progress = self._progress_queues.new_queue()
        try:
            future = self._executor.submit(
                render_sweep,
                self._lesson,
                self._params(),
                spec.name,
                values,
                progress,
                self._text_scale,
            )
            image, diverged = wait_with_progress(future, progress, self.progress, self._stop)
        except LabError as error:
            self.status.content = f"Sweep failed: {error}"
            return
        except TabClosed:
            raise
        except Exception:  # a bug or a dead render process: say so, keep the tab
            LOGGER.exception("the sweep of %s failed", spec.name)
            self.status.content = "Sweep failed (see the server log); try again."
            return
        self.image.image = image
        self.progress.value = 100.0
        params = self._params()
        lengths = {
            self._lesson.duration_for(dataclasses.replace(params, **{spec.name: value}))
            for value in values
        }
        length = f" of {lengths.pop():g} s" if len(lengths) == 1 else ""
        self.status.content = f"Done: {len(values)} runs{length}." + (
            f" {diverged} diverged (gaps in the curves)." if diverged else ""
        )
