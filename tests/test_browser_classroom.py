"""A classroom in Chromium: the presenter types values, a follower's page shows them and the
report of them; the follower's projector layout leaves the 3D view more than half of a
1280 × 720 screen; "Try it myself" gives the follower a sandbox with those values, and the
challenge it passes shows as passed in the presenter's Class tab."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
from helpers import PAGE_WAIT_S, wait_until
from test_browser_lessons import Page

from lab.server.app import LabServer
from lab.server.follower import TRY_IT_LABEL
from lab.server.panels.report_view import REPORT_IMAGE_LABEL
from lessons import LESSONS

pytestmark = pytest.mark.browser

#: How soon a follower's page shows a value the presenter typed [s] (measured: well under 1 s;
#: the deadline leaves room for a loaded 2-core CI machine).
FOLLOW_S = 10.0
#: Values that pass pid_terms' "No sag without a model" (checked on the sandbox's own report).
NO_SAG = {"Ki [N": "40", "Kd [N": "4"}
NO_SAG_TITLE = "No sag without a model"
PROJECTOR_SCREEN = {"width": 1280, "height": 720}
CANVAS_WIDTH = """() => Math.max(...[...document.querySelectorAll('canvas')]
  .map((c) => c.getBoundingClientRect().width))"""


@pytest.fixture(scope="module")
def lab() -> Iterator[LabServer]:
    server = LabServer(LESSONS, "pid_terms", port=0, present=True)
    yield server
    server.stop()


def report_src(page: Page) -> str | None:
    images = page.page.locator("img[src^='blob:']")
    return images.first.get_attribute("src") if images.count() else None


def test_a_follower_sees_what_the_presenter_types_then_tries_it_and_the_class_sees_the_pass(
    browser, lab: LabServer
) -> None:
    presenter = Page(browser, lab.url)
    follower = Page(browser, f"{lab.follower_url}&projector=1", screen=PROJECTOR_SCREEN)
    try:
        presenter.page.get_by_text(LESSONS["pid_terms"].title).first.wait_for()
        follower.page.get_by_text(TRY_IT_LABEL).first.wait_for()
        follower.page.get_by_text(REPORT_IMAGE_LABEL[:20]).first.wait_for()
        wait_until(lambda: len(lab.followers) == 1, PAGE_WAIT_S, "the follower")
        session = lab.presenter_session()
        assert session is not None
        wait_until(lambda: report_src(follower) is not None, PAGE_WAIT_S, "a mirrored report")
        before = report_src(follower)
        for label, text in NO_SAG.items():
            box = presenter.number_box(label)
            box.select_text()
            box.press_sequentially(text, delay=60)
        wait_until(
            lambda: session.params.ki == 40.0 and session.params.kd == 4.0,
            PAGE_WAIT_S,
            "the presenter's values",
        )
        typed_s = time.perf_counter()
        wait_until(
            lambda: (
                follower.number_box("Ki [N").input_value() == "40"
                and follower.number_box("Kd [N").input_value() == "4"
            ),
            FOLLOW_S,
            "the values in the follower's page",
        )
        follow_s = time.perf_counter() - typed_s
        wait_until(
            lambda: (
                session.tab.report.last is not None
                and session.tab.report.last.run.params.ki == 40.0
                and session.tab.report.last.run.params.kd == 4.0
                and report_src(follower) != before
            ),
            PAGE_WAIT_S,
            "the presenter's new report in the follower's page",
        )
        kp = session.params.kp
        box = follower.number_box("Kp [N")  # viser greys the slider, not its number box
        box.select_text()
        box.press_sequentially("99", delay=60)
        box.press("Enter")
        wait_until(lambda: box.input_value() == f"{kp:g}", FOLLOW_S, "the presenter's Kp put back")
        assert session.params.kp == kp, "a follower's typing never reaches the presenter"
        width = follower.page.evaluate(CANVAS_WIDTH)
        assert width >= PROJECTOR_SCREEN["width"] / 2, f"the 3D view is {width} px wide"
        follower.page.screenshot(path="/tmp/robot_lab_follower.png")

        follower.page.get_by_text(TRY_IT_LABEL).first.click()
        wait_until(lambda: not lab.followers and len(lab.sessions) == 2, PAGE_WAIT_S, "a sandbox")
        sandbox = next(s for s in lab.sessions.values() if s is not session)
        assert (sandbox.params.ki, sandbox.params.kd) == (40.0, 4.0)
        wait_until(
            lambda: follower.number_box("Kp [N").is_enabled(), PAGE_WAIT_S, "its own sliders"
        )
        wait_until(lambda: sandbox.tab.report.last is not None, PAGE_WAIT_S, "its report")
        report = sandbox.tab.report.last
        assert report is not None
        assert NO_SAG_TITLE in [c.title for c in report.run.challenges if c.passed]
        presenter.page.get_by_text("Class", exact=True).first.click()
        presenter.page.get_by_role("cell", name=NO_SAG_TITLE).first.wait_for()
        presenter.page.screenshot(path="/tmp/robot_lab_presenter_class.png")
        print(f"follower showed the typed values {follow_s:.2f} s after the presenter's change")
        assert presenter.errors == [], "\n".join(presenter.errors)
        assert follower.errors == [], "\n".join(follower.errors)
    finally:
        presenter.context.close()
        follower.context.close()
