"""The lab in a notebook: a lesson run shows itself (its report, metrics and challenges), and
:func:`lab.notebook.show` embeds a running lab."""

from __future__ import annotations

import base64
import html
import io
import re

import pytest
from PIL import Image

from lab.lesson import LessonRun, run_lesson
from lab.plots.render import REPORT_DPI, REPORT_SIZE_IN
from lessons.pid_terms import LESSON, Params

REPORT_PX = (round(REPORT_SIZE_IN[0] * REPORT_DPI), round(REPORT_SIZE_IN[1] * REPORT_DPI))


@pytest.fixture(scope="module")
def run() -> LessonRun[Params, object]:
    return run_lesson(LESSON, Params(kp=40.0), duration_s=0.5)


def test_a_run_shows_itself_as_its_report_figure_in_png(run: LessonRun[Params, object]) -> None:
    png = run._repr_png_()
    assert png is not None, "a run of a registered lesson should draw its report"
    image = Image.open(io.BytesIO(png))
    assert image.format == "PNG"
    assert image.size == REPORT_PX, f"the report should be {REPORT_PX} px, got {image.size}"


def test_a_runs_html_holds_the_report_every_metric_and_each_challenges_verdict(
    run: LessonRun[Params, object],
) -> None:
    page = run._repr_html_()
    match = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert match, "the HTML should carry the report inline as a base64 PNG"
    assert Image.open(io.BytesIO(base64.b64decode(match.group(1)))).size == REPORT_PX
    for key in run.as_json():
        if key not in ("challenges", "diverged", "divergence_reason"):
            assert f"<code>{key}</code>" in page, f"the metrics table should list {key}"
    for challenge in run.challenges:
        verdict = "PASS" if challenge.passed else "fail"
        row = f"<tr><td>{verdict}</td><td>{html.escape(challenge.title)}</td>"
        assert row in page, f"the challenge {challenge.title!r} should show {verdict}"


def test_a_notebook_gets_both_forms_from_one_bundle(run: LessonRun[Params, object]) -> None:
    bundle = run._repr_mimebundle_()
    assert set(bundle) == {"text/html", "image/png"}
    assert isinstance(bundle["image/png"], bytes)
    assert Image.open(io.BytesIO(bundle["image/png"])).size == REPORT_PX
    assert base64.b64encode(bundle["image/png"]).decode() in str(bundle["text/html"])


def test_a_run_of_an_unregistered_lesson_shows_its_table_without_a_figure(
    run: LessonRun[Params, object],
) -> None:
    import dataclasses

    @dataclasses.dataclass(frozen=True)
    class NotebookParams:
        kp: float = 1.0

    stranger = dataclasses.replace(run, params=NotebookParams())
    assert stranger._repr_png_() is None
    page = stranger._repr_html_()
    assert "<img" not in page and "Fast and gentle" in page
