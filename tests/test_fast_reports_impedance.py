"""The impedance/admittance report, built once and blitted, shows what a full draw shows; the
shortcuts of its run (vectorised targets, the shared tip trace) give the numbers they replace."""

from __future__ import annotations

import dataclasses
import io

import mujoco
import numpy as np
import pytest
from helpers import differing_px
from PIL import Image

from lab.lesson import LessonRun, run_lesson
from lab.plots.render import figure_to_png, figure_to_rgb, new_figure
from lessons.impedance_admittance import LESSON, Metrics, Params, nominal_model
from lessons.impedance_admittance import scenarios as sc
from lessons.impedance_admittance.model import scenario_of

#: Pixels a blitted report may differ by from a full draw: where a curve crosses an axes' frame
#: blitting draws the curve over the frame (tests/test_blitted_figure.py), in three plots.
FRAME_CROSSINGS_PX = 150


def _full_draw(figure: object) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(figure_to_png(figure))).convert("RGB"))  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def runs() -> dict[str, LessonRun[Params, Metrics]]:
    model = LESSON.load_model()
    cases = {
        "default": Params(),
        "stiffer": Params(stiffness_x_n_m=700.0),
        "admittance": Params(controller="admittance"),
    }
    return {name: run_lesson(LESSON, params, model=model) for name, params in cases.items()}


def test_a_blitted_report_after_slider_changes_matches_a_full_draw_of_the_same_run(
    runs: dict[str, LessonRun[Params, Metrics]],
) -> None:
    figure = new_figure()
    for name in ("default", "stiffer", "default", "admittance", "stiffer"):
        LESSON.draw_report(figure, runs[name])
        blitted = figure_to_rgb(figure)
        differing = differing_px(blitted, _full_draw(figure))
        assert differing <= FRAME_CROSSINGS_PX, (
            f"{name}: {differing} px of the blitted report differ from a full draw"
        )


def test_another_run_changes_the_image_and_the_same_run_gives_the_same_one(
    runs: dict[str, LessonRun[Params, Metrics]],
) -> None:
    figure = new_figure()
    LESSON.draw_report(figure, runs["default"])
    first = figure_to_rgb(figure)
    LESSON.draw_report(figure, runs["stiffer"])
    second = figure_to_rgb(figure)
    assert differing_px(first, second) > 500, "K_d x 500 → 700 N/m must change the report"
    LESSON.draw_report(figure, runs["default"])
    assert np.array_equal(figure_to_rgb(figure), first), "the same run must give the same image"


def test_the_report_is_built_once_per_figure_and_again_when_the_table_changes_shape(
    runs: dict[str, LessonRun[Params, Metrics]],
) -> None:
    figure = new_figure()
    LESSON.draw_report(figure, runs["default"])
    axes = list(figure.axes)
    LESSON.draw_report(figure, runs["stiffer"])
    assert figure.axes == axes, "a slider change updates the same axes"
    LESSON.draw_report(figure, runs["admittance"])  # one more row: the inner K_D limit
    assert figure.axes != axes and len(figure.axes) == 4, "a new table shape rebuilds the figure"
    figure.clear()
    LESSON.draw_report(figure, runs["default"])
    assert len(figure.axes) == 4, "a cleared figure is built again"


def test_the_vectorised_targets_are_the_per_period_targets() -> None:
    scenario = scenario_of(Params(approach_time_s=0.45))
    t_s = np.arange(0.0, sc.SCENARIO_END_S, 0.001)
    positions, rates = scenario.targets_and_rates(t_s)
    for k in range(0, len(t_s), 7):
        position, rate = scenario.target(float(t_s[k]))
        np.testing.assert_allclose(positions[k], position, rtol=0, atol=1e-15)
        np.testing.assert_allclose(rates[k], rate, rtol=0, atol=1e-13)


def test_the_shared_tip_trace_is_mujocos_forward_kinematics_computed_once_per_trace(
    runs: dict[str, LessonRun[Params, Metrics]],
) -> None:
    model, trace = nominal_model(), runs["default"].result.trace
    shared = sc.nominal_tip_trace(model, trace)
    assert sc.nominal_tip_trace(model, trace) is shared, "a second call reuses the first"
    data = mujoco.MjData(model)
    for k in (0, 1500, len(trace) - 1):
        data.qpos[:] = trace.q[k]
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(
            shared.position_m[k], data.site("ee").xpos[[0, 2]], rtol=0, atol=1e-12
        )
    other = dataclasses.replace(trace, q=trace.q.copy())
    assert sc.nominal_tip_trace(model, other) is not shared, "another trace gets its own"
