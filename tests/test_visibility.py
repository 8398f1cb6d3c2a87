"""A tab hidden for long gives its live arm back: its session closes and its place among
``max_sessions`` is free; shown again, its lesson starts anew with the values it had. Driven
over viser's protocol and the page's own report (the script's HTTP request), and in Chromium."""

from __future__ import annotations

import http.client
import re
from collections.abc import Iterator
from typing import Any

import pytest
from helpers import PAGE_WAIT_S, open_tab, wait_until

from lab.errors import LabError
from lab.server.app import LabServer
from lab.server.protocol_client import ProtocolClient
from lab.server.visibility import ROUTE, visibility_script
from lessons import LESSONS

RELEASE_S = 0.5


@pytest.fixture
def lab() -> Iterator[LabServer]:
    server = LabServer(
        LESSONS, "pid_terms", port=0, render_processes=0, release_hidden_after_s=RELEASE_S
    )
    yield server
    server.stop()


def report(server: LabServer, query: str) -> int:
    """What the page's script does: GET the visibility route with its query; the status."""
    connection = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    try:
        connection.request("GET", f"/{ROUTE}?{query}")
        return connection.getresponse().status
    finally:
        connection.close()


def visibility_token(client: ProtocolClient) -> str:
    message = client.wait_for(lambda m: "visibilitychange" in str(m.get("source", "")))
    found = re.search(r'token: "([\w-]+)"', str(message["source"]))
    assert found is not None, message["source"]
    return found.group(1)


def status_text(client: ProtocolClient) -> str:
    """The newest content of a markdown that mentions the tab being hidden or full."""
    texts = [
        str((m.get("updates") or m.get("props") or {}).get("_markdown") or "")
        for m in client.messages()
    ]
    return next((t for t in reversed(texts) if "hidden" in t or "full" in t), "")


def test_a_tab_hidden_long_enough_is_released_and_restored_with_its_values(lab) -> None:
    client, session = open_tab(lab)
    try:
        token = visibility_token(client)
        kp = client.gui_uuid("Kp")
        client.send_gui_value(kp, 77.0)
        wait_until(lambda: session.params.kp == 77.0, what="Kp = 77")
        assert report(lab, f"token={token}&hidden=1") == 204
        wait_until(lambda: not lab.sessions, what="the hidden tab's session to be released")
        wait_until(lambda: not session._thread.is_alive(), what="its simulation thread to end")
        wait_until(lambda: "was hidden" in status_text(client), what="the tab to say why")
        assert report(lab, f"token={token}&hidden=0") == 204
        wait_until(lambda: len(lab.sessions) == 1, what="the session restored")
        (restored,) = lab.sessions.values()
        assert restored is not session and restored.params.kp == 77.0, "the values kept"
        wait_until(lambda: restored.stats.frames > 3, what="the restored arm to run")
    finally:
        client.close()


def test_a_tab_shown_again_before_the_delay_keeps_its_session(lab) -> None:
    client, session = open_tab(lab)
    try:
        token = visibility_token(client)
        assert report(lab, f"token={token}&hidden=1") == 204
        assert report(lab, f"token={token}&hidden=0") == 204
        frames = session.stats.frames
        wait_until(lambda: session.stats.frames > frames + 30, what="the arm to run on")
        assert list(lab.sessions.values()) == [session], "the same session, never released"
    finally:
        client.close()


def test_a_released_place_goes_to_another_tab_and_the_first_is_told_the_lab_is_full() -> None:
    lab = LabServer(
        LESSONS, "pid_terms", port=0, render_processes=0, max_sessions=1,
        release_hidden_after_s=RELEASE_S,
    )  # fmt: skip
    clients: list[Any] = []
    try:
        first, _ = open_tab(lab)
        clients.append(first)
        token = visibility_token(first)
        assert report(lab, f"token={token}&hidden=1") == 204
        wait_until(lambda: "was hidden" in status_text(first), what="the first tab released")
        second, _ = open_tab(lab)
        clients.append(second)
        assert report(lab, f"token={token}&hidden=0") == 204
        wait_until(lambda: "The lab is full (1 sessions)" in status_text(first), what="full")
        assert len(lab.sessions) == 1
    finally:
        for client in clients:
            client.close()
        lab.stop()


@pytest.mark.parametrize(
    ("query", "status"),
    [
        ("token=unknown&hidden=1", 404),
        ("hidden=1", 400),
        ("token=a&token=b&hidden=1", 400),
        ("token=a&hidden=yes", 400),
        ("token=" + "a" * 300 + "&hidden=1", 414),
    ],
)
def test_a_report_that_names_no_watched_tab_or_is_malformed_is_refused(
    lab, query: str, status: int
) -> None:
    assert report(lab, query) == status


def test_the_script_reports_through_the_pages_own_route_with_its_token() -> None:
    script = visibility_script("abc")
    assert "visibilitychange" in script and '"robot-lab/visibility"' in script
    assert 'token: "abc"' in script and "keepalive: true" in script


def test_a_release_delay_that_is_not_positive_is_refused() -> None:
    with pytest.raises(LabError, match="release_hidden_after_s=0 must be > 0 s"):
        LabServer(LESSONS, "pid_terms", port=0, render_processes=0, release_hidden_after_s=0)


@pytest.mark.browser
def test_in_chromium_a_hidden_page_gives_its_arm_back_and_gets_it_again(browser) -> None:
    lab = LabServer(
        {"pid_terms": LESSONS["pid_terms"]}, "pid_terms", port=0, release_hidden_after_s=RELEASE_S
    )
    context = browser.new_context(viewport={"width": 1366, "height": 768})
    page = context.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    hide = """hidden => {
        Object.defineProperty(document, 'hidden', {configurable: true, get: () => hidden});
        document.dispatchEvent(new Event('visibilitychange'));
    }"""
    try:
        page.goto(lab.url)
        title = LESSONS["pid_terms"].title
        page.get_by_text(title, exact=False).first.wait_for(timeout=PAGE_WAIT_S * 1000)
        wait_until(lambda: len(lab.sessions) == 1, PAGE_WAIT_S, "the tab's session")
        page.evaluate(hide, True)
        wait_until(lambda: not lab.sessions, PAGE_WAIT_S, "the hidden page's session released")
        page.get_by_text("This tab was hidden", exact=False).first.wait_for(
            timeout=PAGE_WAIT_S * 1000
        )
        page.evaluate(hide, False)
        wait_until(lambda: len(lab.sessions) == 1, PAGE_WAIT_S, "the session restored")
        page.get_by_text("Welcome back", exact=False).first.wait_for(timeout=PAGE_WAIT_S * 1000)
        assert not errors, errors
    finally:
        context.close()
        lab.stop()
