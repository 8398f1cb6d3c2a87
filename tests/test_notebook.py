"""The lab in a notebook: a lesson run shows itself (its report, metrics and challenges), and
:func:`lab.notebook.show` embeds a running lab."""

from __future__ import annotations

import base64
import html
import io
import os
import re
import signal
import subprocess
import sys
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import pytest
from PIL import Image

from lab import notebook
from lab.errors import LabError, ParameterError
from lab.lesson import LessonRun, run_lesson
from lab.plots.render import REPORT_DPI, REPORT_SIZE_IN
from lessons.pid_terms import LESSON, Params

ROOT = Path(__file__).resolve().parents[1]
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


# --- lab.notebook.show -----------------------------------------------------------------------


@pytest.fixture
def no_hub(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """A kernel on the student's own machine; any lab a test starts is ended after it."""
    monkeypatch.delenv(notebook.HUB_PREFIX_VARIABLE, raising=False)
    yield
    notebook.stop()


def test_show_starts_a_lab_whose_page_opens_the_lesson_with_the_given_values(
    no_hub: None,
) -> None:
    pytest.importorskip("IPython")
    frame = notebook.show("pid_terms", kp=40, gravity_compensation=True, height=600)
    query = parse_qs(urlsplit(frame.src).query)
    assert query == {"lesson": ["pid_terms"], "kp": ["40"], "gravity_compensation": ["true"]}
    assert urlsplit(frame.src).hostname == "127.0.0.1", "the lab must listen on this machine only"
    assert frame.height == 600
    with urllib.request.urlopen(frame.src, timeout=10) as response:
        assert response.status == 200
        assert b"<html" in response.read(4096).lower()

    first = notebook.running_lab()
    assert first is not None
    again = notebook.show("lqr")
    assert notebook.running_lab() is first, "a second show() should reuse the running lab"
    assert urlsplit(again.src).port == first.port and "lesson=lqr" in again.src

    notebook.stop()
    assert notebook.running_lab() is None
    assert first.process.returncode is not None, "stop() should end the lab's process"
    with pytest.raises(OSError):
        urllib.request.urlopen(first.url, timeout=2)


def test_under_jupyterhub_show_opens_the_proxied_lab_and_starts_nothing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    pytest.importorskip("IPython")
    monkeypatch.setenv(notebook.HUB_PREFIX_VARIABLE, "/user/alice/")
    frame = notebook.show("pid_terms", kp=40)
    assert frame.src == "/user/alice/robot-lab/?lesson=pid_terms&kp=40"
    assert notebook.running_lab() is None


@pytest.mark.parametrize(
    ("prefix", "url"),
    [
        ("/user/alice/", "/user/alice/robot-lab/?q"),
        ("/user/bob", "/user/bob/robot-lab/?q"),
        ("/", "/robot-lab/?q"),
    ],
)
def test_the_hub_url_sits_under_the_users_prefix(prefix: str, url: str) -> None:
    assert notebook.hub_url(prefix, "q") == url


def test_a_parameter_value_is_checked_before_anything_starts() -> None:
    with pytest.raises(ParameterError, match=r"kp=1000000.0: out of range; valid: 0 … 200"):
        notebook.lesson_query("pid_terms", {"kp": 1e6})
    with pytest.raises(ParameterError, match="kq"):
        notebook.lesson_query("pid_terms", {"kq": 1.0})
    with pytest.raises(LabError, match="unknown lesson 'pid'"):
        notebook.lesson_query("pid", {})
    assert notebook.lesson_query("pid_terms", {"kp": 20.0}) == "lesson=pid_terms", (
        "a value equal to its default is left out of the link, as the lab's own links do"
    )


def test_show_without_ipython_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "IPython", None)
    monkeypatch.setitem(sys.modules, "IPython.display", None)
    with pytest.raises(LabError, match="needs IPython"):
        notebook.show("pid_terms")
    assert notebook.running_lab() is None


def test_the_lab_ends_when_the_kernel_exits(no_hub: None) -> None:
    pytest.importorskip("IPython")
    script = (
        "from lab import notebook\n"
        "notebook.show('pid_terms')\n"
        "print(notebook.running_lab().process.pid, flush=True)\n"
    )
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    kernel = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=90, env=env
    )
    assert kernel.returncode == 0, kernel.stderr[-2000:]
    pid = int(kernel.stdout.split()[-1])
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return
    os.kill(pid, signal.SIGKILL)  # never leave it behind, even when the test fails
    pytest.fail(f"the lab (pid {pid}) should have ended with the interpreter that started it")
