"""Whatever a student sets, a lesson runs, measures, checks its challenges and draws its report:
every slider at both ends of its range and every choice, one at a time, in every lesson."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from lab.errors import LabError
from lab.lesson import Lesson, run_lesson
from lab.parameters import param_specs
from lab.plots import new_figure
from lessons import LESSONS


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
    model = lesson.load_model()
    figure = new_figure()
    failures = []
    for parameter, value in _extremes(lesson):
        if parameter in dict(lesson.headless_defaults):
            continue  # the slow headless extras are exercised by each lesson's own tests
        params = dataclasses.replace(lesson.default_params(), **{parameter: value})
        try:
            run = run_lesson(lesson, params, model=model)
            lesson.draw_report(figure, run)
            run.as_json()
        except LabError:
            continue  # a refusal that names the value is fine; a crash is not
        except Exception as error:  # noqa: BLE001 - collecting every failure, then failing
            failures.append(f"{parameter}={value}: {type(error).__name__}: {error}")
    assert not failures, "\n".join(failures)
