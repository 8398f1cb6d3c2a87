"""The MPC report, built once and blitted, looks as a full draw of the same run does, changes
with the parameters, redraws its background only when its view changes, and is built again when
its shape changes (the arm's run, the sweep)."""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

import numpy as np
import pytest
from helpers import (
    count_full_draws,
    differing_off_the_frames,
    differing_px,
    full_draw_of_report,
)
from matplotlib.figure import Figure

from lab.lesson import LessonRun, run_lesson
from lab.plots.render import figure_to_rgb, new_figure
from lessons import LESSONS

#: Pixels a blitted report may differ by from a full draw of the same run, away from the axes'
#: left and right frames (where a curve crosses a legend, blitting draws it over the legend).
#: The frames themselves are left out: the limits' dotted lines run from frame to frame
#: (blitting draws them over the frames, a full draw the frames over them).
BLIT_TOLERANCE_PX = 150
SCALES = (1.0, 1.25)


def _run(**changes: Any) -> LessonRun[Any, Any]:
    lesson = LESSONS["mpc"]
    return run_lesson(lesson, dataclasses.replace(lesson.default_params(), **changes))


def _full_draw(run: LessonRun[Any, Any], scale: float) -> np.ndarray:
    return full_draw_of_report(LESSONS["mpc"], run, scale)


def _draw(figure: Figure, run: LessonRun[Any, Any]) -> np.ndarray:
    LESSONS["mpc"].draw_report(figure, run)
    return figure_to_rgb(figure)


@pytest.mark.parametrize("scale", SCALES)
def test_after_a_slider_change_the_blitted_report_is_a_full_draw_of_the_same_run(
    scale: float,
) -> None:
    figure = new_figure(text_scale=scale)
    first = _run(horizon_steps=40)
    second = _run(horizon_steps=60, torque_limit_nm=15.0, angle_max_rad=1.0)
    before = _draw(figure, first)
    after = _draw(figure, second)
    differing = differing_off_the_frames(figure, after, _full_draw(second, scale))
    assert differing <= BLIT_TOLERANCE_PX, f"{differing} px differ from a full draw"
    assert differing_px(after, before) > 2000, "other parameters change the report"


@pytest.mark.parametrize("scale", SCALES)
def test_a_change_that_keeps_the_view_draws_no_new_background(scale: float) -> None:
    figure = new_figure(text_scale=scale)
    first, second = _run(), _run(disturbance_nm=1.5)
    _draw(figure, first)
    draws = count_full_draws(figure)
    image = _draw(figure, second)
    assert draws == [], "the same rounded-out limits and layout keep the background"
    differing = differing_off_the_frames(figure, image, _full_draw(second, scale))
    assert differing <= BLIT_TOLERANCE_PX, f"{differing} px differ from a full draw"


@pytest.mark.parametrize("scale", SCALES)
def test_a_figure_reused_across_shapes_is_a_full_draw_of_each_run(scale: float) -> None:
    figure = new_figure(text_scale=scale)
    runs = [_run(), _run(plant="arm2"), _run(horizon_sweep=True), _run(controller="lqr_clipped")]
    runs.append(runs[0])
    for k, run in enumerate(runs):
        image = _draw(figure, run)
        differing = differing_off_the_frames(figure, image, _full_draw(run, scale))
        assert differing <= BLIT_TOLERANCE_PX, f"run {k}: {differing} px differ from a full draw"


def test_a_title_that_needs_more_room_moves_the_panels_and_redraws_the_background() -> None:
    figure = new_figure(text_scale=1.25)
    short, long = _run(), _run(plant="arm2", disturbance_nm=-4.5, torque_limit_nm=17.5)
    _draw(figure, short)
    top = figure.axes[0].get_position().y1
    draws = count_full_draws(figure)
    image = _draw(figure, long)
    assert differing_off_the_frames(figure, image, _full_draw(long, 1.25)) <= BLIT_TOLERANCE_PX
    if figure.axes[0].get_position().y1 != top:
        assert draws, "a moved panel is a new view"


def test_a_figure_cleared_by_someone_else_is_built_again() -> None:
    figure = new_figure()
    run = _run()
    _draw(figure, run)
    figure.clear()
    figure.add_subplot().plot([0, 1], [0, 1])
    image = _draw(figure, run)
    assert differing_off_the_frames(figure, image, _full_draw(run, 1.0)) <= BLIT_TOLERANCE_PX


@pytest.mark.parametrize("factor", (0.6, 1.3, 2.5))
def test_the_solve_time_panel_keeps_its_view_when_the_machine_is_slower_or_faster(
    factor: float,
) -> None:
    """The solve times are wall-clock: the same run on a busier or a quicker machine keeps the
    panel's limits (set by the control period) and so the background."""
    figure = new_figure()
    first = _run()
    _draw(figure, first)
    solve_axes = next(a for a in figure.axes if a.get_yscale() == "log")
    view = solve_axes.get_ylim()
    timed = copy.deepcopy(first)
    timed.metrics.comparison_traces["mpc"].signals["solve_time"][:] *= factor
    draws = count_full_draws(figure)
    _draw(figure, timed)
    assert solve_axes.get_ylim() == view
    assert draws == [], "the same view keeps the background"
