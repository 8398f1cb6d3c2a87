"""``lab.lesson``: the step keys every lesson's JSON carries, a sweep reading metrics by key, the
sweep ranges lessons declare and the first steps of "What to try"."""

from __future__ import annotations

import dataclasses

import pytest

from lab.analysis.step_metrics import StepMetrics
from lab.errors import LabError
from lab.lesson import STEP_METRIC_KEYS, SweepRange, first_steps, sweep
from lessons import LESSONS
from lessons.pid_terms import LESSON, Params
from lessons.ziegler_nichols import Params as ZieglerNicholsParams


def test_every_step_metric_key_names_a_step_metrics_attribute() -> None:
    attributes = {f.name for f in dataclasses.fields(StepMetrics)}
    assert set(STEP_METRIC_KEYS.values()) <= attributes, (
        f"{set(STEP_METRIC_KEYS.values()) - attributes} are not StepMetrics attributes"
    )


def test_a_sweep_reads_each_metric_by_the_key_robot_lab_run_json_prints() -> None:
    result = sweep(LESSON, Params(), "kp", [20.0, 40.0], duration_s=0.6)
    for key, attribute in STEP_METRIC_KEYS.items():
        expected = [getattr(run.metrics.step, attribute) for run in result.runs]
        if any(isinstance(value, bool) for value in expected):  # a flag: not a swept number
            with pytest.raises(LabError, match="must be a number"):
                result.metric(key)
            continue
        assert result.metric(key) == pytest.approx(expected, nan_ok=True), (
            f"sweep metric {key!r} should be StepMetrics.{attribute} of each run"
        )
    assert result.metric("torque_rms_nm") == [run.metrics.torque_rms_nm for run in result.runs]


def test_a_sweep_metric_that_is_not_a_json_key_is_an_error_naming_the_keys() -> None:
    result = sweep(LESSON, Params(), "kp", [20.0, 40.0], duration_s=0.3)
    with pytest.raises(LabError, match=r"'overshoot'.*overshoot_pct"):
        result.metric("overshoot")


@pytest.mark.parametrize("name", list(LESSONS))
def test_every_lessons_default_sweep_ranges_are_numeric_and_rise_inside_their_ranges(
    name: str,
) -> None:
    lesson = LESSONS[name]
    for entry in lesson.sweep_ranges():
        spec, low, high = entry.resolved(lesson.params_type)
        assert spec.kind == "float" and spec.low <= low < high <= spec.high, (
            f"{name}: the sweep of {entry.parameter} starts from {low} … {high}"
        )


def test_a_sweep_of_a_parameter_that_is_not_a_number_is_refused_with_a_reason() -> None:
    with pytest.raises(LabError, match="only a numeric parameter can be swept; rule is choice"):
        SweepRange("rule").resolved(ZieglerNicholsParams)


def test_a_sweep_range_outside_the_parameters_range_is_refused() -> None:
    with pytest.raises(LabError, match="must rise inside"):
        SweepRange("kp", 5.0, 1e6).resolved(ZieglerNicholsParams)


def test_the_first_steps_are_the_numbered_items_of_what_to_try() -> None:
    narrative = (
        "# Title\n\n## What to try\n1. Raise Kp:\n   it rings.\n2. Add Kd.\n3. Third.\n\n## Next\n"
    )
    assert first_steps(narrative, count=2) == ("Raise Kp: it rings.", "Add Kd.")
    assert first_steps("no such section") == ()


def test_a_lesson_sharing_a_narrative_shows_the_first_step_of_its_own_part() -> None:
    arm = LESSONS["lqr_arm2"]
    assert arm.narrative == LESSONS["lqr"].narrative, "the two LQR lessons share one narrative"
    joint_step = first_steps(arm.narrative, count=1, section="`lqr`")
    arm_step = first_steps(arm.narrative, count=1, section="`lqr_arm2`")
    assert arm_step != joint_step
    part = arm.narrative[arm.narrative.index("(`lqr_arm2`)") :]
    assert arm_step[0].split(":")[0] in part, f"{arm_step} is not from the arm's part"


@pytest.mark.parametrize("name", list(LESSONS))
def test_every_lesson_has_a_first_step_to_show_beside_its_controls(name: str) -> None:
    assert first_steps(LESSONS[name].narrative), f"{name}'s narrative has no 'What to try' steps"
