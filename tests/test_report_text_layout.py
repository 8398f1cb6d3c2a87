"""Every lesson's report keeps its texts apart and inside the image, at the normal text size and
at the projector layout's larger one; a larger text scale keeps the image's pixels."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pytest

from lab.lesson import LessonRun, run_lesson
from lab.plots.render import figure_to_rgb, new_figure, scaled_layout, text_scale
from lab.plots.text_layout import text_collisions
from lab.server.frame import PROJECTOR_TEXT_SCALE
from lessons import LESSONS

SCALES = (1.0, PROJECTOR_TEXT_SCALE)


@functools.cache
def _default_run(name: str) -> LessonRun[Any, Any]:
    lesson = LESSONS[name]
    return run_lesson(lesson, lesson.params_type())


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("name", list(LESSONS))
def test_a_report_has_no_texts_over_each_other_or_past_its_edge(name: str, scale: float) -> None:
    figure = new_figure(text_scale=scale)
    LESSONS[name].draw_report(figure, _default_run(name))
    collisions = text_collisions(figure)
    assert not collisions, "\n".join(str(c) for c in collisions)


EXPERIMENTS = [(name, e.name) for name, lesson in LESSONS.items() for e in lesson.experiments]


@functools.cache
def _experiment_result(name: str, experiment: str) -> Any:
    lesson = LESSONS[name]
    (found,) = [e for e in lesson.experiments if e.name == experiment]
    return found.run(lesson.params_type(), lambda fraction: None)


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize(("name", "experiment"), EXPERIMENTS)
def test_an_experiments_figure_has_no_texts_over_each_other_or_past_its_edge(
    name: str, experiment: str, scale: float
) -> None:
    (found,) = [e for e in LESSONS[name].experiments if e.name == experiment]
    figure = new_figure(text_scale=scale)
    found.draw(figure, _experiment_result(name, experiment))
    collisions = text_collisions(figure)
    assert not collisions, "\n".join(str(c) for c in collisions)


@pytest.mark.parametrize("scale", SCALES)
def test_a_sweeps_figure_has_no_texts_over_each_other_or_past_its_edge(scale: float) -> None:
    from lab.plots.sweep import draw_sweep

    figure = new_figure(text_scale=scale)
    series = [
        ("settling time [s]", np.linspace(1.0, 3.0, 9).tolist()),
        ("overshoot [%]", np.linspace(5.0, 30.0, 9).tolist()),
        ("steady-state error [mrad]", np.linspace(0.0, 3.0, 9).tolist()),
    ]
    draw_sweep(figure, "Integral gain Ki [N·m/(rad·s)]", np.linspace(0, 40, 9).tolist(), series, 20)
    assert not text_collisions(figure)


def test_a_report_drawn_again_at_another_scale_on_its_figure_has_no_collisions_either() -> None:
    # the server draws each run on a reused figure: a figure built at one scale stays right
    run = _default_run("pid_terms")
    for scale in (PROJECTOR_TEXT_SCALE, 1.0):
        figure = new_figure(text_scale=scale)
        for _ in range(2):
            LESSONS["pid_terms"].draw_report(figure, run)
        assert not text_collisions(figure)


def test_a_larger_text_scale_keeps_the_image_size_and_draws_the_text_larger() -> None:
    images, heights = [], []
    for scale in SCALES:
        figure = new_figure(text_scale=scale)
        text = figure.text(0.5, 0.5, "Kp [N·m/rad]", fontsize=10)
        images.append(figure_to_rgb(figure))
        heights.append(text.get_window_extent().height)
        assert text_scale(figure) == scale
    assert images[0].shape == images[1].shape == (500, 800, 3)
    assert heights[1] / heights[0] == pytest.approx(PROJECTOR_TEXT_SCALE, rel=0.1)


def test_a_scaled_layout_widens_each_margin_and_gap_by_the_text_scale() -> None:
    figure = new_figure(text_scale=1.25)
    layout = scaled_layout(figure, left=0.08, right=0.98, bottom=0.1, top=0.9, hspace=0.2)
    assert layout == pytest.approx(
        {"left": 0.1, "right": 0.975, "bottom": 0.125, "top": 0.875, "hspace": 0.25}
    )
    assert scaled_layout(new_figure(), left=0.08) == {"left": 0.08}
    with pytest.raises(TypeError, match="'middle'"):
        scaled_layout(figure, middle=0.5)
    with pytest.raises(ValueError, match="text_scale"):
        new_figure(text_scale=float("nan"))


def test_the_collision_finder_names_texts_over_each_other_and_past_the_edge() -> None:
    figure = new_figure()
    figure.set_layout_engine(None)
    axes = figure.add_axes((0.1, 0.1, 0.8, 0.8))
    axes.set_xlim(0, 1)
    axes.set_title("a title long enough to reach the other one", loc="left")
    axes.text(0.5, 1.01, "the other one", transform=axes.transAxes)
    figure.text(0.98, 0.5, "cut at the edge")
    axes.set_xticks([0.0, 5.0])  # a tick outside the view is not drawn: not a collision
    found = [str(c) for c in text_collisions(figure)]
    assert any("'a title long enough" in c and "'the other one'" in c for c in found), found
    assert any("'cut at the edge' passes the figure's edge" in c for c in found), found
    assert len(found) == 2, found


def test_hidden_axes_and_legends_do_not_count() -> None:
    figure = new_figure()
    figure.set_layout_engine(None)
    axes = figure.add_axes((0.1, 0.1, 0.8, 0.8))
    axes.plot(np.arange(3), label="curve")
    axes.legend(loc="center").set_visible(False)
    axes.text(0.5, 0.5, "curve", transform=axes.transAxes, ha="center", va="center")
    hidden = figure.add_axes((0.1, 0.1, 0.8, 0.8))
    hidden.set_title("under the legend")
    hidden.set_visible(False)
    table = figure.add_axes((0.1, 0.1, 0.8, 0.8))
    table.axis("off")
    assert text_collisions(figure) == []


# -- pid_terms, ziegler_nichols, frequency_response, mpc: other parameters -----------------------

#: Parameters whose values lengthen a report's texts or change its structure: long gains with
#: a fifth torque term, a diverging run; a relay, a rule with long gains; a loop whose model
#: step diverges (an axis offset over the axes); the 2-link arm, and the longest figure title.
OTHER_PARAMETERS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("pid_terms", {"gravity_compensation": True, "kp": 112.5, "ki": 137.0, "kd": 2.35}),
    ("pid_terms", {"kp": 200.0, "ki": 400.0, "kd": 0.0, "target_rad": -2.5}),
    ("ziegler_nichols", {"live_relay": True, "relay_amplitude_nm": 0.37}),
    ("ziegler_nichols", {"rule": "tyreus_luyben", "operating_angle_rad": 1.57, "step_rad": 0.1}),
    ("frequency_response", {"kp": 300.0, "ki": 500.0, "kd": 0.0, "actuator_lag_s": 0.05}),
    ("mpc", {"plant": "arm2"}),
    (
        "mpc",
        {
            "plant": "arm2",
            "controller": "lqr_clipped",
            "horizon_steps": 100,
            "mpc_rate_hz": 50.0,
            "target_rad": -1.45,
            "angle_max_rad": 0.35,
            "torque_limit_nm": 17.5,
            "disturbance_nm": -4.5,
        },
    ),
)


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize(
    ("name", "changes"), OTHER_PARAMETERS, ids=[name for name, _ in OTHER_PARAMETERS]
)
def test_a_report_keeps_its_texts_apart_for_other_parameters_too(
    name: str, changes: dict[str, Any], scale: float
) -> None:
    lesson = LESSONS[name]
    run = run_lesson(lesson, lesson.params_type(**changes))
    figure = new_figure(text_scale=scale)
    lesson.draw_report(figure, run)
    collisions = text_collisions(figure)
    assert not collisions, "\n".join(str(c) for c in collisions)


# -- pole placement, LQR, LQR on the 2-link arm: other parameters, and one figure reused ----------
# Their titles carry the run's numbers (a 2 × 4 gain, "settling not reached", a push that is not
# recovered from) and their pole maps' labels the view's extent: longer values than the defaults'.

_POLE_AND_LQR_CASES: dict[str, dict[str, dict[str, Any]]] = {
    "pole_placement": {
        "fast_and_light": {"wn_rad_s": 30.0, "zeta": 0.1, "observer_speed": 5.0},
        "slow_real_poles": {"wn_rad_s": 1.0, "real_poles": True, "real_pole_ratio": 10.0},
        "big_step": {"q0_rad": 2.8, "step_rad": -1.0, "start_offset_rad": 0.2, "zeta": 1.5},
    },
    "lqr": {
        "stiff": {"log10_q_angle": 5.0, "log10_q_velocity": -3.0, "log10_r_torque": -4.0},
        "soft_upright": {
            "q0_rad": -3.0,
            "log10_q_angle": -1.0,
            "log10_q_velocity": 3.0,
            "log10_r_torque": 2.0,
            "step_rad": -1.0,
        },
        "saturated": {"torque_limit_nm": 0.5, "step_rad": 1.0, "log10_q_angle": -0.7},
    },
    "lqr_arm2": {
        "stiff": {"log10_q_angle": 5.0, "log10_q_velocity": -2.3, "log10_r_torque": -3.7},
        "weak": {
            "torque_limit_nm": 1.0,
            "push_torque_nm": 20.0,
            "log10_q_angle": -0.7,
            "log10_q_velocity": -1.3,
            "log10_r_torque": -0.3,
        },
    },
}


@functools.cache
def _pole_and_lqr_run(name: str, case: str) -> LessonRun[Any, Any]:
    import dataclasses  # here, not at the top: this block's additions stay in one place

    lesson = LESSONS[name]
    params = dataclasses.replace(lesson.params_type(), **_POLE_AND_LQR_CASES[name][case])
    return run_lesson(lesson, params)


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize(
    ("name", "case"),
    [(name, case) for name, cases in _POLE_AND_LQR_CASES.items() for case in cases],
)
def test_pole_and_lqr_reports_keep_their_texts_apart_with_other_parameters(
    name: str, case: str, scale: float
) -> None:
    figure = new_figure(text_scale=scale)
    LESSONS[name].draw_report(figure, _pole_and_lqr_run(name, case))
    collisions = text_collisions(figure)
    assert not collisions, "\n".join(str(c) for c in collisions)


@pytest.mark.parametrize("name", list(_POLE_AND_LQR_CASES))
def test_pole_and_lqr_reports_on_one_reused_figure_keep_their_texts_apart(name: str) -> None:
    # the figure is laid out once; its titles are wrapped and its grid labels placed per run
    runs = [_pole_and_lqr_run(name, case) for case in _POLE_AND_LQR_CASES[name]]
    for scale in SCALES:
        figure = new_figure(text_scale=scale)
        for run in [*runs, _default_run(name)]:
            LESSONS[name].draw_report(figure, run)
            collisions = text_collisions(figure)
            assert not collisions, "\n".join(str(c) for c in collisions)


# -- mrac, adaptive_arm, impedance_admittance, computed_torque, mpc_swing_up: other runs --------
#: Runs whose texts are longer or placed otherwise than the default's: (lesson, parameters,
#: duration [s] or None for the lesson's, whether the run is marked diverged).
OTHER_RUNS: dict[str, tuple[str, dict[str, Any], float | None, bool]] = {
    "mrac-sines": ("mrac", {"reference": "sines"}, None, False),
    "mrac-ramp-slow": ("mrac", {"reference": "ramp", "log10_gamma": -1.0}, None, False),
    "mrac-diverged": ("mrac", {}, None, True),
    "adaptive_arm-not_exciting": (
        "adaptive_arm",
        {"trajectory": "not_exciting", "compare_on_sim": True},
        12.0,
        False,
    ),
    "adaptive_arm-diverged": ("adaptive_arm", {"log10_gamma": 3.0}, 3.0, True),
    "adaptive_arm-too_short": ("adaptive_arm", {}, 0.01, False),
    "impedance_admittance-admittance": (
        "impedance_admittance",
        {"controller": "admittance", "inner_kd_nms_rad": 200.0},
        None,
        False,
    ),
    "impedance_admittance-compared": (
        "impedance_admittance",
        {"compare_on_sim": True},
        None,
        False,
    ),
    "impedance_admittance-diverged": ("impedance_admittance", {}, None, True),
    "computed_torque-compared-diverged": (
        "computed_torque",
        {"compare_on_sim": True},
        None,
        True,
    ),
    "computed_torque_arm7-payload": (
        "computed_torque_arm7",
        {
            "payload_kg": 3.0,
            "mass_error_pct": -50.0,
            "controller": "robust",
            "speed": 2.0,
            "trajectory": "sines",
        },
        None,
        False,
    ),  # fmt: skip
    "mpc_swing_up-no_way_up": (
        "mpc_swing_up",
        {"torque_limit_nm": 0.5, "horizon_steps": 5},
        None,
        False,
    ),
}
#: The longest reason the simulation gives.
LONG_REASON = "a joint spun faster than 100 rad/s (or became NaN): the loop is unstable"


@functools.cache
def _other_run(case: str) -> LessonRun[Any, Any]:
    import dataclasses

    from lab.sim.divergence import Divergence

    name, values, duration_s, diverged = OTHER_RUNS[case]
    lesson = LESSONS[name]
    run = run_lesson(lesson, lesson.params_type(**values), duration_s=duration_s)
    if diverged:  # as the simulation would have stopped it (the trace kept)
        result = dataclasses.replace(run.result, divergence=Divergence(1.0, LONG_REASON))
        run = dataclasses.replace(run, result=result)
    return run


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("case", list(OTHER_RUNS))
def test_other_runs_of_these_reports_have_no_texts_over_each_other_or_past_the_edge(
    case: str, scale: float
) -> None:
    figure = new_figure(text_scale=scale)
    LESSONS[OTHER_RUNS[case][0]].draw_report(figure, _other_run(case))
    collisions = text_collisions(figure)
    assert not collisions, "\n".join(str(c) for c in collisions)


@pytest.mark.parametrize("scale", SCALES)
def test_a_reused_blitted_report_places_a_diverged_runs_banner_clear_of_the_texts(
    scale: float,
) -> None:
    figure = new_figure(text_scale=scale)
    lesson = LESSONS["impedance_admittance"]
    for run in (
        _default_run("impedance_admittance"),
        _other_run("impedance_admittance-diverged"),
    ):
        lesson.draw_report(figure, run)
        collisions = text_collisions(figure)
        assert not collisions, "\n".join(str(c) for c in collisions)
