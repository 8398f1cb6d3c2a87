"""The computed-torque and MRAC reports, built once and blitted, look as a full draw of the same
run does, change with the parameters, and redraw their background only when their view
changes."""

from __future__ import annotations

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

from lab.lesson import LessonRun, run_lesson
from lab.plots.render import figure_to_rgb, new_figure
from lessons import LESSONS

#: Pixels a blitted report may differ by from a full draw of the same run, away from the plots'
#: left and right frames (where a curve crosses a legend, blitting draws it over the legend).
#: The frames themselves are left out: every trace starts at t = 0 on the left one (blitting
#: draws the curves over it, a full draw the frame over them).
BLIT_TOLERANCE_PX = 150


def _run(name: str, **changes: Any) -> LessonRun[Any, Any]:
    lesson = LESSONS[name]
    return run_lesson(lesson, dataclasses.replace(lesson.default_params(), **changes))


def _full_draw(name: str, run: LessonRun[Any, Any]) -> np.ndarray:
    return full_draw_of_report(LESSONS[name], run)


#: A slider change per lesson that changes the view, and one that keeps it.
NEW_VIEW = {
    "computed_torque": {"kp": 400.0, "mass_error_pct": 20.0},
    "computed_torque_arm7": {"kp": 400.0, "mass_error_pct": 20.0},
    "mrac": {"omega_m_rad_s": 2.0, "log10_gamma": 1.5},
}
SAME_VIEW = {"computed_torque": {"kp": 850.0}, "mrac": {"zeta_m": 0.95}}


@pytest.mark.parametrize("name", sorted(NEW_VIEW))
def test_after_a_slider_change_the_blitted_report_is_a_full_draw_of_the_same_run(
    name: str,
) -> None:
    figure = new_figure()
    first, second = _run(name), _run(name, **NEW_VIEW[name])
    LESSONS[name].draw_report(figure, first)
    before = figure_to_rgb(figure)
    LESSONS[name].draw_report(figure, second)
    after = figure_to_rgb(figure)
    assert differing_off_the_frames(figure, after, _full_draw(name, second)) <= BLIT_TOLERANCE_PX
    assert differing_px(after, before) > 2000, "other gains change the report"


@pytest.mark.parametrize("name", sorted(SAME_VIEW))
def test_a_change_that_keeps_the_view_draws_no_new_background(name: str) -> None:
    figure = new_figure()
    first, second = _run(name), _run(name, **SAME_VIEW[name])
    LESSONS[name].draw_report(figure, first)
    figure_to_rgb(figure)
    draws = count_full_draws(figure)
    LESSONS[name].draw_report(figure, second)
    image = figure_to_rgb(figure)
    assert draws == [], "the same rounded-out limits keep the background"
    assert differing_px(image, _full_draw(name, first)) > 500, "yet the curves moved"
    assert differing_off_the_frames(figure, image, _full_draw(name, second)) <= BLIT_TOLERANCE_PX
