"""A student's first minutes in every lesson, in a real Chromium: the main sliders on
arrival, the report at its width (kept across lesson switches, wider where the window has the
room), a scope that shows the last six seconds, typed values that stay as typed, a sign while a
report is on its way, a default sweep that runs, and not one console error on load, lesson
switch or use."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from helpers import PAGE_WAIT_S, wait_until

from lab.server.app import LabServer
from lab.server.frame import report_panel_width_px
from lab.server.panels.downloads import CSV, PNG
from lab.server.panels.report_view import COMPUTING_LABEL, REPORT_IMAGE_LABEL
from lab.server.panels.scope import SCOPE_REBUILD_S, SCOPE_WINDOW_S
from lab.server.report import RenderedReport
from lessons import LESSONS

pytestmark = pytest.mark.browser

SMALL_SCREEN = {"width": 1366, "height": 768}
LARGE_SCREEN = {"width": 1920, "height": 1080}
#: The report image is drawn at least this wide [px] in the right-hand panel.
MIN_REPORT_WIDTH_PX = 540
#: The report image is this much narrower than its panel (the panel's padding) [px].
REPORT_PADDING_PX = 18.5
#: A click on a page that software WebGL keeps busy can take long to land [ms].
CLICK_TIMEOUT_MS = 60_000

SCOPE_STATE = """() => {
  const charts = Object.values((window.__viserTestpoints || {}).uplots || {});
  return charts.map(({chart}) => ({
    x: [chart.scales.x.min, chart.scales.x.max],
    left: [chart.scales.left.min, chart.scales.left.max],
    ticks: chart.axes.map((axis) => (axis._splits || []).length),
  }));
}"""
REPORT_WIDTH = """() => {
  const image = document.querySelector("img[src^='blob:']");
  return image === null ? null : image.getBoundingClientRect().width;
}"""


class Page:
    """A page and every console error and page error it raised."""

    def __init__(
        self,
        browser: Any,
        url: str,
        screen: dict[str, int] = SMALL_SCREEN,
        pixel_ratio: float = 1.0,
    ) -> None:
        self.context = browser.new_context(viewport=screen, device_scale_factor=pixel_ratio)
        self.context.set_default_timeout(PAGE_WAIT_S * 1000)
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.page.on("console", self._console)
        self.page.on("pageerror", lambda e: self.errors.append(f"page error: {e}"))
        self.page.goto(url)

    def _console(self, message: Any) -> None:
        if message.type == "error":
            self.errors.append(f"console: {message.text} (at {message.location.get('url')})")

    def pick_lesson(self, current_title: str, title: str) -> None:
        """Choose another lesson from the Lesson dropdown, as a student does."""
        self.page.locator(f'input[value="{current_title}"]').first.click(timeout=CLICK_TIMEOUT_MS)
        self.page.get_by_role("option", name=title).first.click(timeout=CLICK_TIMEOUT_MS)

    def number_box(self, label: str) -> Any:
        return (
            self.page.locator("label", has_text=label)
            .first.locator("xpath=ancestor::div[3]")
            .locator(".mantine-NumberInput-input")
            .first
        )

    def report_width(self) -> float:
        """The report image's width [px] once the layout has settled (the same twice running)."""
        self.page.get_by_text(REPORT_IMAGE_LABEL[:20]).first.wait_for(timeout=PAGE_WAIT_S * 1000)
        previous = None
        deadline = time.perf_counter() + 20.0
        while time.perf_counter() < deadline:
            width = self.page.evaluate(REPORT_WIDTH)
            if width is not None and width == previous:
                return float(width)
            previous = width
            time.sleep(0.3)
        raise AssertionError(f"the report's width did not settle (last {previous} px)")


@pytest.fixture
def lab(browser: Any) -> Iterator[tuple[LabServer, Page]]:
    server = LabServer(LESSONS, "pid_terms", port=0)
    page = Page(browser, server.url)
    try:
        yield server, page
    finally:
        page.context.close()
        server.stop()


def session_of(server: LabServer, lesson: str) -> Any:
    sessions = [s for s in server.sessions.values() if s.lesson.name == lesson]
    return sessions[0] if sessions else None


def wait_for_lesson(server: LabServer, page: Page, lesson: str) -> Any:
    page.page.get_by_text(LESSONS[lesson].title, exact=False).first.wait_for(
        timeout=PAGE_WAIT_S * 1000
    )
    wait_until(lambda: session_of(server, lesson) is not None, PAGE_WAIT_S, f"the {lesson} session")
    session = session_of(server, lesson)
    wait_until(lambda: session.stats.reports >= 1, 60, f"{lesson}'s first report")
    return session


def test_every_lesson_opens_with_its_sliders_its_report_and_a_true_scope_and_no_errors(
    lab,
) -> None:
    server, page = lab
    previous = None
    for name, lesson in LESSONS.items():
        if previous is not None:
            page.pick_lesson(LESSONS[previous].title, lesson.title)
        session = wait_for_lesson(server, page, name)
        sliders = page.page.locator("[role=slider]")
        wait_until(lambda: sliders.count() > 0, PAGE_WAIT_S, f"{name}'s sliders")  # noqa: B023
        assert any(sliders.nth(k).is_visible() for k in range(sliders.count())), (
            f"{name}: a student should see a slider on arrival"
        )
        width = page.report_width()
        assert width >= MIN_REPORT_WIDTH_PX, f"{name}: the report is only {width:.0f} px wide"
        tabs = page.page.locator("[role=tab]")
        rows = {round(tabs.nth(k).bounding_box()["y"]) for k in range(tabs.count())}
        assert len(rows) == 1, f"{name}: the panel's tabs wrap onto {len(rows)} rows"
        wait_until(
            lambda: len(session.tab.scope.samples) > 20,  # noqa: B023
            PAGE_WAIT_S,
            f"{name}'s scope samples",
        )
        charts = page.page.evaluate(SCOPE_STATE)
        assert len(charts) == 1, f"{name}: one live scope, not {len(charts)}"
        wait_until(
            lambda: page.page.evaluate(SCOPE_STATE)[0]["x"] == [-SCOPE_WINDOW_S, 0.0],
            10,
            f"{name}'s scope on its −6 … 0 s axis",
        )
        (scope,) = page.page.evaluate(SCOPE_STATE)
        span = scope["left"][1] - scope["left"][0]
        assert span >= lesson.scope.left_min_span - 1e-9, f"{name}: the left axis spans {span}"
        wait_until(
            lambda: all(count > 0 for count in page.page.evaluate(SCOPE_STATE)[0]["ticks"]),
            SCOPE_REBUILD_S + 20,
            f"{name}'s scope drawing ticks on every axis",
        )
        previous = name
    assert page.errors == [], "no console error on load, switch or use:\n" + "\n".join(page.errors)


@pytest.mark.parametrize(
    ("screen", "pixel_ratio"),
    [(LARGE_SCREEN, 1.0), (SMALL_SCREEN, 2.0)],
    ids=["1920x1080", "1366x768-at-2x"],
)
def test_the_report_takes_the_room_the_window_has_and_keeps_it_across_a_lesson_switch(
    browser: Any, screen: dict[str, int], pixel_ratio: float
) -> None:
    server = LabServer(LESSONS, "pid_terms", port=0)
    page = Page(browser, server.url, screen, pixel_ratio)
    expected = report_panel_width_px(screen["width"]) - REPORT_PADDING_PX
    try:
        for previous, name in ((None, "pid_terms"), ("pid_terms", "ziegler_nichols")):
            if previous is not None:
                page.pick_lesson(LESSONS[previous].title, LESSONS[name].title)
            wait_for_lesson(server, page, name)
            width = page.report_width()
            assert abs(width - expected) < 2, (
                f"{name} in a {screen['width']} px window (pixel ratio {pixel_ratio}): the report "
                f"should be {expected:.0f} px wide, it is {width:.0f} px"
            )
        assert page.errors == [], "\n".join(page.errors)
    finally:
        page.context.close()
        server.stop()


def test_a_typed_value_stays_as_typed_and_a_clamped_one_says_so(browser) -> None:
    server = LabServer(LESSONS, "impedance_admittance", port=0)
    page = Page(browser, server.url)
    try:
        session = wait_for_lesson(server, page, "impedance_admittance")
        box = page.number_box("K_d x [N")
        box.select_text()
        box.press_sequentially("1500", delay=80)
        wait_until(lambda: session.params.stiffness_x_n_m == 1500.0, PAGE_WAIT_S, "K_d x = 1500")
        time.sleep(2.5)  # past the pause after which a clamped value is written back
        assert box.input_value() == "1500", "what the student typed stays in the box"
        assert session.params.stiffness_x_n_m == 1500.0, "and is the value in use"
        box.select_text()
        box.press_sequentially("5000", delay=80)  # above the range: 3000 is used and shown
        wait_until(lambda: box.input_value() == "3000", PAGE_WAIT_S, "the clamped value in the box")
        assert session.params.stiffness_x_n_m == 3000.0
        label = page.page.locator("label", has_text="K_d x [N").first.text_content()
        assert "kept within 50 … 3000 N/m" in label, f"the label says why: {label!r}"
        assert page.errors == [], "\n".join(page.errors)
    finally:
        page.context.close()
        server.stop()


def test_a_report_on_its_way_is_marked_until_it_lands_and_the_default_sweep_runs(lab) -> None:
    server, page = lab
    wait_for_lesson(server, page, "pid_terms")
    page.pick_lesson(LESSONS["pid_terms"].title, LESSONS["lqr"].title)
    session = wait_for_lesson(server, page, "lqr")
    page.page.get_by_text(REPORT_IMAGE_LABEL[:20]).first.wait_for(timeout=PAGE_WAIT_S * 1000)
    reports = session.stats.reports
    # A report can land before a page busy with software WebGL draws the sign: hold the
    # report until the browser has shown it, so the test sees the sign however slow the page.
    sign_seen = threading.Event()
    show = session.tab.report.show

    def show_once_the_sign_is_seen(report: RenderedReport) -> None:
        sign_seen.wait(PAGE_WAIT_S)
        show(report)

    session.tab.report.show = show_once_the_sign_is_seen  # type: ignore[method-assign]
    box = page.number_box("log10 Q_angle")
    box.select_text()
    box.press_sequentially("1.5", delay=80)
    page.page.get_by_text(COMPUTING_LABEL[:20]).first.wait_for(timeout=PAGE_WAIT_S * 1000)
    sign_seen.set()
    wait_until(lambda: session.params.log10_q_angle == 1.5, PAGE_WAIT_S, "log10 Q_angle = 1.5")
    wait_until(lambda: session.stats.reports > reports, 60, "the new report")
    page.page.get_by_text(REPORT_IMAGE_LABEL[:20]).first.wait_for(timeout=PAGE_WAIT_S * 1000)
    page.page.get_by_role("tab", name="Sweep").click(timeout=CLICK_TIMEOUT_MS)
    page.page.get_by_role("button", name="Run sweep").click(timeout=CLICK_TIMEOUT_MS)
    page.page.get_by_text("Done:", exact=False).first.wait_for(timeout=180_000)
    assert page.errors == [], "\n".join(page.errors)


def test_the_downloads_keep_their_full_names_and_the_rule_comparison_fits_its_panel(
    browser: Any,
) -> None:
    server = LabServer(LESSONS, "ziegler_nichols", port=0)
    page = Page(browser, server.url)
    try:
        session = wait_for_lesson(server, page, "ziegler_nichols")
        for button, name in (
            (CSV, "ziegler_nichols_run.csv"),
            (PNG, "ziegler_nichols_report.png"),
        ):
            with page.page.expect_download(timeout=PAGE_WAIT_S * 1000) as download:
                page.page.get_by_role("button", name=button).first.click(timeout=CLICK_TIMEOUT_MS)
            assert download.value.suggested_filename == name, "the name a student saves"
            content = Path(download.value.path()).read_bytes()
            if button == CSV:
                header = content.decode().splitlines()[0]
                assert header.startswith("t_s,"), f"a CSV of the run: {header[:60]!r}"
                rows = len(content.decode().splitlines()) - 1
                assert rows == len(session.tab.report.last.run.result.trace.t_s)
            else:
                assert content.startswith(b"\x89PNG"), "a PNG image"
        page.page.get_by_role("tab", name="Experiments").click(timeout=CLICK_TIMEOUT_MS)
        page.page.get_by_text("Compare the rules", exact=True).first.click(timeout=CLICK_TIMEOUT_MS)
        page.page.get_by_role("button", name="Run: Compare the rules").click(
            timeout=CLICK_TIMEOUT_MS
        )
        table = page.page.locator("table", has_text="peak torque").first
        table.wait_for(timeout=180_000)
        width, needed, room = table.evaluate(
            "(t) => [t.getBoundingClientRect().width, t.scrollWidth, t.parentElement.clientWidth]"
        )
        assert needed <= width + 1 and width <= room + 1, (
            f"the table needs {needed} px, is {width} px wide, and its panel has {room} px"
        )
        assert page.errors == [], "\n".join(page.errors)
    finally:
        page.context.close()
        server.stop()
