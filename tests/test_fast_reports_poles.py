"""The pole-placement and LQR reports, built once and blitted, look as a full draw of the same run
does, change with the parameters, and redraw their background only when the view changes."""

from __future__ import annotations

import dataclasses
import io
from typing import Any

import numpy as np
import pytest
from helpers import count_full_draws, differing_px
from matplotlib.image import imread

from lab.lesson import LessonRun, run_lesson
from lab.plots.pole_map import PoleMap, nice_ceil, rounded_out
from lab.plots.render import figure_to_png, figure_to_rgb, new_figure
from lessons import LESSONS

#: Pixels a blitted report may differ by from a full draw of the same run: where a curve crosses
#: an axes' frame (blitting draws the curve over it) and where the Q/R locus dots touch a grid
#: label of the pole map (a full draw puts the label over them) — a few dozen in 400 000.
BLIT_TOLERANCE_PX = 150
#: A run long enough to show the step (and, on the arm, the push at 1.5 s) [s].
DURATION_S = {"pole_placement": 1.0, "lqr": 1.0, "lqr_arm2": 2.0}
#: The slider each lesson's benchmark moves, and a second value.
SLIDER_CHANGES = {
    "pole_placement": {"wn_rad_s": 14.0},
    "lqr": {"log10_q_angle": 3.5},
    "lqr_arm2": {"log10_q_angle": 4.0},
}
#: A change that keeps every view (axis limits, pole-map extent, static titles).
SAME_VIEW_CHANGES = {
    "pole_placement": {"torque_limit_nm": 9.5},
    "lqr": {"torque_limit_nm": 9.5},
    "lqr_arm2": {"noise_std_rad": 0.0005},
}


def _run(lesson_name: str, **changes: Any) -> LessonRun[Any, Any]:
    lesson = LESSONS[lesson_name]
    params = dataclasses.replace(lesson.default_params(), **changes)
    return run_lesson(lesson, params, duration_s=DURATION_S[lesson_name])


def _full_draw(lesson_name: str, run: LessonRun[Any, Any]) -> np.ndarray:
    """The report of ``run`` on a fresh figure, drawn in full (as for a download)."""
    figure = new_figure()
    LESSONS[lesson_name].draw_report(figure, run)
    rgba = imread(io.BytesIO(figure_to_png(figure)))
    return np.round(rgba[..., :3] * 255).astype(np.uint8)


@pytest.mark.parametrize("lesson_name", sorted(SLIDER_CHANGES))
def test_after_a_slider_change_the_blitted_report_is_a_full_draw_of_the_same_run(
    lesson_name: str,
) -> None:
    lesson = LESSONS[lesson_name]
    figure = new_figure()
    first, second = _run(lesson_name), _run(lesson_name, **SLIDER_CHANGES[lesson_name])
    lesson.draw_report(figure, first)
    before = figure_to_rgb(figure)
    lesson.draw_report(figure, second)
    after = figure_to_rgb(figure)
    differing = differing_px(after, _full_draw(lesson_name, second))
    assert differing <= BLIT_TOLERANCE_PX, (
        f"{lesson_name}: after the slider change {differing} px differ from a full draw"
    )
    changed = differing_px(after, before)
    assert changed > 2000, (
        f"{lesson_name}: other parameters should change the report ({changed} px)"
    )


@pytest.mark.parametrize("lesson_name", sorted(SAME_VIEW_CHANGES))
def test_a_change_that_keeps_the_view_draws_no_new_background(lesson_name: str) -> None:
    lesson = LESSONS[lesson_name]
    figure = new_figure()
    first, second = _run(lesson_name), _run(lesson_name, **SAME_VIEW_CHANGES[lesson_name])
    lesson.draw_report(figure, first)
    figure_to_rgb(figure)
    draws = count_full_draws(figure)
    lesson.draw_report(figure, second)
    image = figure_to_rgb(figure)
    assert draws == [], f"{lesson_name}: the view is the same, the background should be reused"
    differing = differing_px(image, _full_draw(lesson_name, second))
    assert differing <= BLIT_TOLERANCE_PX, f"{lesson_name}: {differing} px differ from a full draw"


@pytest.mark.parametrize("lesson_name", sorted(SLIDER_CHANGES))
def test_a_figure_cleared_by_someone_else_is_built_again(lesson_name: str) -> None:
    lesson = LESSONS[lesson_name]
    figure = new_figure()
    run = _run(lesson_name)
    lesson.draw_report(figure, run)
    figure_to_rgb(figure)
    figure.clear()
    figure.add_subplot().plot([0, 1], [0, 1])
    lesson.draw_report(figure, run)
    differing = differing_px(figure_to_rgb(figure), _full_draw(lesson_name, run))
    assert differing <= BLIT_TOLERANCE_PX, f"{lesson_name}: {differing} px differ after a clear"


def test_nice_ceil_rounds_up_to_a_short_ladder_of_round_values() -> None:
    cases = {0.37: 0.4, 1.0: 1.0, 1.01: 1.2, 31.0: 40.0, 52.5: 60.0, 0.0081: 0.01, 8.5: 10.0}
    for value, expected in cases.items():
        assert nice_ceil(value) == pytest.approx(expected), f"nice_ceil({value})"
    assert nice_ceil(0.0) == 1.0 and nice_ceil(float("nan")) == 1.0, "a degenerate span: 1"


def test_a_rounded_out_view_contains_the_data_and_stays_for_small_changes() -> None:
    low, high = rounded_out(3.25, 6.1)
    assert low <= 3.25 and high >= 6.1, (low, high)
    assert high - low <= 1.5 * (6.1 - 3.25), f"not much wider than the data: {low, high}"
    assert rounded_out(3.28, 6.05) == (low, high), "a small change keeps the view"


def test_the_pole_map_redraws_its_grid_only_when_its_extent_changes() -> None:
    axes = new_figure().add_subplot()
    pole_map = PoleMap(axes, ("open loop", "closed loop"))
    pole_map.update({"open loop": [3.7, -4.1], "closed loop": [-5.0 + 5.0j, -5.0 - 5.0j]})
    grid_texts = list(axes.texts)
    view = pole_map.view
    pole_map.update({"open loop": [3.7, -4.1], "closed loop": [-5.5 + 5.5j, -5.5 - 5.5j]})
    assert pole_map.view == view and list(axes.texts) == grid_texts, "same extent: same grid"
    pole_map.update({"open loop": [3.7, -4.1], "closed loop": [-20 + 20j, -20 - 20j]})
    assert pole_map.view != view, "poles twice as far: a wider view"
    xy = np.asarray(pole_map.lines["closed loop"].get_xydata())
    assert xy[:, 0] == pytest.approx([-20, -20]), "the markers moved to the new poles"
    left, right = axes.get_xlim()
    assert left < -20 < right and axes.get_ylim()[1] > 20, "and the view holds them"
