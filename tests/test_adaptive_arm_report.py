"""The adaptive_arm report and the shared parameter-estimate plot: what they draw and print is
what the run measured."""

from __future__ import annotations

import numpy as np
import pytest

from lab.lesson import LessonRun, run_lesson
from lab.plots import new_figure
from lab.plots.parameter_estimates import draw_parameter_estimates, relative_error_pct
from lab.plots.render import figure_to_rgb
from lessons.adaptive_arm import LESSON, Metrics, Params
from lessons.adaptive_arm.report import metrics_text


@pytest.fixture(scope="module")
def short_run() -> LessonRun[Params, Metrics]:
    return run_lesson(LESSON, Params(pick_up_at_s=1.0), duration_s=2.0)


def test_relative_error_is_100_times_estimate_minus_truth_over_truth_with_a_truth_per_sample() -> (
    None
):
    estimates = np.array([[1.0, -2.0], [1.5, -1.0]])
    assert np.allclose(relative_error_pct(estimates, [2.0, -1.0]), [[-50, -100], [-25, 0]])
    changing = np.array([[1.0, -1.0], [3.0, -1.0]])
    assert np.allclose(relative_error_pct(estimates, changing), [[0, -100], [-50, 0]])


def test_the_estimate_plot_draws_one_line_per_parameter_and_a_zero_line() -> None:
    figure = new_figure()
    axes = figure.add_subplot()
    t = np.linspace(0.0, 1.0, 50)
    estimates = np.stack([1.0 + np.exp(-t), 2.0 - np.exp(-t)], axis=1)
    draw_parameter_estimates(axes, t, estimates, np.array([1.0, 2.0]), ["a", "b"], 80.0)
    assert [line.get_label() for line in axes.get_lines()[:2]] == ["a", "b"]
    assert np.allclose(axes.get_lines()[0].get_ydata(), 100 * np.exp(-t))
    assert axes.get_ylim() == (-80.0, 80.0)


def test_the_report_prints_the_runs_own_numbers_and_draws(
    short_run: LessonRun[Params, Metrics],
) -> None:
    text = metrics_text(short_run)
    metrics = short_run.metrics
    for estimate in metrics.estimates:
        assert f"{estimate.estimate:8.4f}" in text and f"{estimate.true:7.4f}" in text
    for tracking in metrics.comparison.values():
        assert f"{1e3 * tracking.max_error_rad:7.3f}" in text
    assert f"{metrics.payload_estimate_kg:.3f} kg" in text
    figure = new_figure()
    LESSON.draw_report(figure, short_run)
    pixels = figure_to_rgb(figure)
    assert np.count_nonzero(np.any(pixels < 200, axis=2)) > 5000, "the report should draw"
    history = metrics.theta_true_history
    assert not np.allclose(history[0], history[-1]), "the truth drawn changes at the pick-up"


def test_the_non_exciting_report_says_the_estimates_need_not_converge() -> None:
    run = run_lesson(LESSON, Params(trajectory="not_exciting"), duration_s=0.5)
    assert "need not converge (no PE)" in metrics_text(run)


def test_with_the_comparison_off_the_table_says_so_and_nothing_is_beaten(
    short_run: LessonRun[Params, Metrics],
) -> None:
    """The browser's default: one run, no computed-torque row to compare (headless turns it on)."""
    metrics = short_run.metrics
    assert set(metrics.comparison) == {"slotine_li"}, "only the run's own row"
    assert metrics.comparison["slotine_li"] == metrics.tracking
    assert "CT wrong model (comparison off)" in metrics_text(short_run)
    passed = {challenge.name: challenge.passed for challenge in short_run.challenges}
    assert passed["beats_the_wrong_model"] is False, "nothing to beat without the comparison"
    assert dict(LESSON.headless_defaults) == {"compare_on_sim": True}, "robot-lab run compares"
