"""``lab.lesson``: the step keys every lesson's JSON carries, and a sweep reading metrics by key."""

from __future__ import annotations

import dataclasses

import pytest

from lab.analysis.step_metrics import StepMetrics
from lab.errors import LabError
from lab.lesson import STEP_METRIC_KEYS, sweep
from lessons.pid_terms import LESSON, Params


def test_every_step_metric_key_names_a_step_metrics_attribute() -> None:
    attributes = {f.name for f in dataclasses.fields(StepMetrics)}
    assert set(STEP_METRIC_KEYS.values()) <= attributes, (
        f"{set(STEP_METRIC_KEYS.values()) - attributes} are not StepMetrics attributes"
    )


def test_a_sweep_reads_each_metric_by_the_key_robot_lab_run_json_prints() -> None:
    result = sweep(LESSON, Params(), "kp", [20.0, 40.0], duration_s=0.6)
    for key, attribute in STEP_METRIC_KEYS.items():
        expected = [getattr(run.metrics.step, attribute) for run in result.runs]
        assert result.metric(key) == pytest.approx(expected, nan_ok=True), (
            f"sweep metric {key!r} should be StepMetrics.{attribute} of each run"
        )
    assert result.metric("torque_rms_nm") == [run.metrics.torque_rms_nm for run in result.runs]


def test_a_sweep_metric_that_is_not_a_json_key_is_an_error_naming_the_keys() -> None:
    result = sweep(LESSON, Params(), "kp", [20.0, 40.0], duration_s=0.3)
    with pytest.raises(LabError, match=r"'overshoot'.*overshoot_pct"):
        result.metric("overshoot")
