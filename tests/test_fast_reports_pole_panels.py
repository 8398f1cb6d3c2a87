"""The pole-placement report redraws only the panels whose view a change moves: after a ωn step
(the benchmark's, 40 % → 60 % of its range, and a drag's small ones), and after other sliders,
the blitted image is a full draw of the same run, at text scale 1 and the projector's 1.25; at
scale 1 a ωn step that keeps the angle's view draws no full background."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
from helpers import count_full_draws, differing_off_the_frames, full_draw_of_report

from lab.lesson import LessonRun, run_lesson
from lab.parameters import spec_named
from lab.plots.render import figure_state, figure_to_rgb, new_figure
from lessons import LESSONS

LESSON = LESSONS["pole_placement"]
#: Pixels a blitted report may differ by from a full draw: where a curve crosses an axes'
#: frame (blitting draws the curve over it), as tests/test_fast_reports_poles.py allows.
BLIT_TOLERANCE_PX = 150
DURATION_S = 1.0  # the step and its settling


def _run(**changes: Any) -> LessonRun[Any, Any]:
    params = dataclasses.replace(LESSON.default_params(), **changes)
    return run_lesson(LESSON, params, duration_s=DURATION_S)


def _benchmark_wn(fraction: float) -> float:
    spec = spec_named(LESSON.params_type, "wn_rad_s")
    return spec.low + fraction * (spec.high - spec.low)


CHANGES = (
    {"wn_rad_s": _benchmark_wn(0.4)},
    {"wn_rad_s": _benchmark_wn(0.6)},
    {"wn_rad_s": _benchmark_wn(0.4)},
    {"wn_rad_s": 13.0},
    {"wn_rad_s": 13.5},
    {"wn_rad_s": 13.5, "zeta": 0.3},
    {"wn_rad_s": 13.5, "q0_rad": 2.0},
    {"wn_rad_s": 30.0},
    {"wn_rad_s": 1.0},
    {"real_poles": True},
)


@pytest.mark.parametrize("text_scale", [1.0, 1.25])
def test_after_each_of_a_run_of_changes_the_panel_blitted_report_is_a_full_draw(
    text_scale: float,
) -> None:
    figure = new_figure(text_scale=text_scale)
    LESSON.draw_report(figure, _run())
    figure_to_rgb(figure)
    for changes in CHANGES:
        run = _run(**changes)
        LESSON.draw_report(figure, run)
        image = figure_to_rgb(figure)
        expected = full_draw_of_report(LESSON, run, text_scale=text_scale)
        differing = differing_off_the_frames(figure, image, expected)
        assert differing <= BLIT_TOLERANCE_PX, (
            f"after {changes} at text scale {text_scale}: {differing} px differ from a full draw"
        )


def test_the_benchmarks_wn_step_redraws_its_panels_without_a_full_background() -> None:
    figure = new_figure()
    LESSON.draw_report(figure, _run(wn_rad_s=_benchmark_wn(0.4)))
    figure_to_rgb(figure)
    report = figure_state(figure)["pole_placement_report"]
    before = dict(report.blitted.views)
    draws = count_full_draws(figure)
    run = _run(wn_rad_s=_benchmark_wn(0.6))
    LESSON.draw_report(figure, run)
    image = figure_to_rgb(figure)
    moved = {
        axes.get_ylabel() for axes, view in report.blitted.views.items() if before[axes] != view
    }
    assert moved == {"torque [N·m]", "velocity [rad/s]", "Im s [rad/s]"}, (
        f"a ωn step moves the torque, velocity and pole map (not the angle): moved {moved}"
    )
    assert draws == [], "the moved panels are redrawn in their cells, not the whole figure"
    differing = differing_off_the_frames(figure, image, full_draw_of_report(LESSON, run))
    assert differing <= BLIT_TOLERANCE_PX, f"{differing} px differ from a full draw"
