"""The frequency-response and Ziegler–Nichols reports, built once and blitted, show what a full
draw of the same run shows, change when the run changes, and keep their background while a
slider moves the curves inside it."""

from __future__ import annotations

import dataclasses
import io
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from helpers import count_full_draws, differing_px
from matplotlib.figure import Figure
from PIL import Image

from lab.lesson import Lesson, LessonRun, run_lesson
from lab.plots.render import figure_to_png, figure_to_rgb, new_figure
from lessons.frequency_response import LESSON as FREQUENCY_RESPONSE
from lessons.frequency_response.report import step_limits
from lessons.ziegler_nichols import LESSON as ZIEGLER_NICHOLS
from lessons.ziegler_nichols.report import scaled_limits

#: Pixels a blitted report may differ by from a full draw: where a curve crosses an axes'
#: frame, a blit draws the curve over the frame, a full draw the frame over the curve.
FRAME_CROSSING_PX = 80

#: Slider values each report is drawn for in turn, on one figure (the last ones are unstable or
#: change the structure: a relay instead of a PID, a rule with other gains).
CASES: dict[str, tuple[dict[str, Any], ...]] = {
    "frequency_response": (
        {"kp": 40.0},
        {"kp": 55.0},
        {"kp": 70.0, "step_rad": 0.05},
        {"kp": 300.0, "ki": 500.0, "kd": 0.0},
    ),
    "ziegler_nichols": (
        {"rule": "manual_p", "kp": 0.8},
        {"rule": "manual_p", "kp": 1.0},
        {"rule": "zn_pid", "operating_angle_rad": 1.0},
        {"live_relay": True},
    ),
}
LESSONS: dict[str, Lesson[Any, Any]] = {
    "frequency_response": FREQUENCY_RESPONSE,
    "ziegler_nichols": ZIEGLER_NICHOLS,
}


def _runs(name: str) -> Iterator[LessonRun[Any, Any]]:
    lesson = LESSONS[name]
    model = lesson.load_model()
    for changes in CASES[name]:
        yield run_lesson(
            lesson, dataclasses.replace(lesson.default_params(), **changes), model=model
        )


def _png_pixels(figure: Figure) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(figure_to_png(figure))).convert("RGB"))


def _fresh_full_draw(lesson: Lesson[Any, Any], run: LessonRun[Any, Any]) -> np.ndarray:
    figure = new_figure()
    lesson.draw_report(figure, run)
    return _png_pixels(figure)


@pytest.mark.parametrize("name", list(CASES))
def test_a_blitted_report_after_slider_changes_is_a_full_draw_of_the_same_run(name: str) -> None:
    lesson, figure = LESSONS[name], new_figure()
    for k, run in enumerate(_runs(name)):
        lesson.draw_report(figure, run)
        blitted = figure_to_rgb(figure)
        for what, expected in (
            ("a full draw of the same figure", _png_pixels(figure)),
            ("a report drawn on a new figure", _fresh_full_draw(lesson, run)),
        ):
            differing = differing_px(blitted, expected)
            assert differing <= FRAME_CROSSING_PX, (
                f"{name}, case {k} ({CASES[name][k]}): {differing} px differ from {what}"
            )


@pytest.mark.parametrize("name", list(CASES))
def test_a_report_drawn_for_other_parameters_changes_and_for_the_same_does_not(name: str) -> None:
    lesson, figure = LESSONS[name], new_figure()
    first, second, *_ = _runs(name)
    lesson.draw_report(figure, first)
    image = figure_to_rgb(figure)
    lesson.draw_report(figure, second)
    changed = figure_to_rgb(figure)
    assert differing_px(changed, image) > 100, "another Kp should change the report"
    lesson.draw_report(figure, first)
    assert np.array_equal(figure_to_rgb(figure), image), "the same run, the same image"


@pytest.mark.parametrize("name", list(CASES))
def test_moving_the_gain_slider_keeps_the_background(name: str) -> None:
    lesson, figure = LESSONS[name], new_figure()
    draws = count_full_draws(figure)
    first, second, *_ = _runs(name)
    for run in (first, second, first):
        lesson.draw_report(figure, run)
        figure_to_rgb(figure)
    assert len(draws) == 1, f"{len(draws)} full draws for three Kp changes: the view should stay"


def test_the_step_is_shown_from_minus_a_quarter_to_two_steps_widened_by_half_steps() -> None:
    step_deg = 2.0
    assert step_limits(np.array([0.0, 2.0, 3.5]), step_deg) == (-0.5, 4.0)
    assert step_limits(np.array([0.0, 4.4]), step_deg) == (-0.5, 5.0), "widened to fit"
    assert step_limits(np.array([-1.2, 2.0]), step_deg) == (-2.0, 4.0)
    assert step_limits(np.array([np.nan, np.inf]), step_deg) == (-0.5, 4.0), "finite values only"


def test_the_ziegler_nichols_scales_widen_by_whole_units_and_keep_their_default_otherwise() -> None:
    assert scaled_limits(np.array([0.5, 0.52]), 0.5, 0.005, (-0.4, 4.8)) == pytest.approx(
        (0.498, 0.524)
    )
    assert scaled_limits(np.array([0.49, 0.53]), 0.5, 0.005, (-0.4, 4.8)) == pytest.approx(
        (0.485, 0.535)
    ), "widened to fit with a margin"
    assert scaled_limits(np.array([np.nan]), 2.0, 0.0, (-1.0, 5.0)) == (1.0, 7.0), "no scale: 1"
