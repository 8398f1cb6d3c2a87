"""Links in a real Chromium: a page opened with ``?lesson=…&kp=…`` starts that lesson with those
values (the sliders show them), a value out of range is clamped and the student told (in a notification that stays until closed), the
address bar follows the setup, and not one console error."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from helpers import PAGE_WAIT_S
from test_browser_lessons import Page, wait_for_lesson

from lab.server.app import LabServer
from lessons import LESSONS

pytestmark = pytest.mark.browser

#: Playwright's waits [ms].
PAGE_WAIT_MS = PAGE_WAIT_S * 1000


@pytest.fixture
def lab(browser: Any) -> Iterator[tuple[LabServer, Any]]:
    server = LabServer(LESSONS, "pid_terms", port=0)
    pages: list[Page] = []

    def open_page(query: str) -> Page:
        pages.append(Page(browser, server.url + query))
        return pages[-1]

    try:
        yield server, open_page
    finally:
        for page in pages:
            page.context.close()
        server.stop()


def test_a_link_opens_its_lesson_with_its_values_on_the_sliders_and_in_the_address(lab) -> None:
    server, open_page = lab
    page = open_page("/?lesson=pid_terms&kp=40&kd=3")
    session = wait_for_lesson(server, page, "pid_terms")
    assert (session.params.kp, session.params.kd) == (40.0, 3.0)
    assert session.params.ki == LESSONS["pid_terms"].default_params().ki
    page.number_box("Kp [").wait_for(timeout=PAGE_WAIT_MS)
    assert page.number_box("Kp [").input_value() == "40"
    assert page.number_box("Kd [").input_value() == "3"
    link = page.page.get_by_role("link", name="Link to this setup")
    link.wait_for(timeout=PAGE_WAIT_MS)
    assert link.get_attribute("href") == "?lesson=pid_terms&kp=40&kd=3"
    page.page.wait_for_url(
        lambda url: url.endswith("/?lesson=pid_terms&kp=40&kd=3"), timeout=PAGE_WAIT_MS
    )
    assert page.errors == [], "\n".join(page.errors)


def test_a_link_to_another_lesson_with_a_value_out_of_range_clamps_it_and_says_so(lab) -> None:
    server, open_page = lab
    page = open_page("/?lesson=lqr&log10_q_angle=9&darkMode")
    session = wait_for_lesson(server, page, "lqr")
    assert session.params.log10_q_angle == 5.0
    note = "log10_q_angle = `9` is outside -1 … 5 log10(1/rad²); 5 log10(1/rad²) is used."
    page.page.get_by_text(note).first.wait_for(timeout=PAGE_WAIT_MS)
    assert page.number_box("log10 Q_angle").input_value() == "5"
    page.page.wait_for_url(
        lambda url: url.endswith("/?lesson=lqr&log10_q_angle=5&darkMode="), timeout=PAGE_WAIT_MS
    )
    assert page.errors == [], "\n".join(page.errors)
