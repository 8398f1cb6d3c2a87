"""What every lesson in the registry must do: run short, stay finite, give strict JSON and draw its
report; and whatever a student sets — every slider at both ends of its range and every choice,
one at a time — run, measure, check its challenges and draw its report."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np
import pytest

from lab.errors import LabError
from lab.lesson import STEP_METRIC_KEYS, Lesson, run_lesson
from lab.parameters import param_specs
from lab.plots import new_figure
from lab.plots.render import figure_to_rgb
from lessons import LESSONS

#: Keys every lesson's JSON carries (tests/test_json_schema.py pins each lesson's keys exactly).
JSON_KEYS = {*STEP_METRIC_KEYS, "challenges", "diverged"}


@pytest.mark.parametrize("lesson_name", sorted(LESSONS))
def test_every_lesson_runs_short_stays_finite_and_draws_its_report(lesson_name: str) -> None:
    lesson = LESSONS[lesson_name]
    lesson_run = run_lesson(lesson, lesson.default_params(), duration_s=0.5)
    trace = lesson_run.result.trace
    assert not lesson_run.diverged, f"{lesson_name} diverged: {lesson_run.result.divergence}"
    assert len(trace) == 500, f"0.5 s at 1 kHz is 500 samples, got {len(trace)}"
    for name in ("q", "qd", "tau"):
        assert np.all(np.isfinite(getattr(trace, name))), f"{lesson_name}: {name} is not finite"
    summary = json.loads(json.dumps(lesson_run.as_json(), allow_nan=False))
    assert set(summary) >= JSON_KEYS, f"missing JSON keys: {JSON_KEYS - set(summary)}"
    assert set(summary["challenges"]) == {c.name for c in lesson.challenges}, "one bool each"
    figure = new_figure()
    lesson.draw_report(figure, lesson_run)
    pixels = figure_to_rgb(figure)
    assert pixels.shape[0] > 100 and pixels.shape[1] > 100, f"tiny figure {pixels.shape}"
    assert np.ptp(pixels) > 0, "the report should not be a blank image"
    assert np.count_nonzero(np.any(pixels < 200, axis=2)) > 1000, "the report should draw lines"


def _extremes(lesson: Lesson[Any, Any]) -> list[tuple[str, Any]]:
    cases: list[tuple[str, Any]] = []
    for spec in param_specs(lesson.params_type):
        if spec.kind == "float":
            cases += [(spec.name, spec.low), (spec.name, spec.high)]
        elif spec.kind == "choice":
            cases += [(spec.name, option) for option in spec.options]
        else:
            cases += [(spec.name, not spec.default)]
    return cases


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LESSONS))
def test_every_slider_at_either_end_runs_measures_and_draws_without_an_exception(
    name: str,
) -> None:
    lesson = LESSONS[name]
    models: dict[str, Any] = {}  # one per MJCF: a setting may pick another model (Lesson.model_for)
    figure = new_figure()
    failures = []
    for parameter, value in _extremes(lesson):
        if parameter in dict(lesson.headless_defaults):
            continue  # the slow headless extras are exercised by each lesson's own tests
        params = dataclasses.replace(lesson.default_params(), **{parameter: value})
        try:
            model_file = lesson.model_file_for(params)
            if model_file not in models:
                models[model_file] = lesson.load_model(params)
            run = run_lesson(lesson, params, model=models[model_file])
            lesson.draw_report(figure, run)
            run.as_json()
        except LabError:
            continue  # a refusal that names the value is fine; a crash is not
        except Exception as error:  # noqa: BLE001 - collecting every failure, then failing
            failures.append(f"{parameter}={value}: {type(error).__name__}: {error}")
    assert not failures, "\n".join(failures)
