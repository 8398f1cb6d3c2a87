"""Links on a real lab server: a tab whose page address asks for a lesson and values starts
there (clamped, and told), the address follows the tab's setup, and only a browser is asked."""

from __future__ import annotations

import http
import json
import re
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator

import pytest
from helpers import wait_until

from lab.server import app
from lab.server.app import LabServer
from lab.server.page_link import ROUTE, Coalesced
from lab.server.protocol_client import ProtocolClient
from lab.server.session import LessonSession
from lessons import LESSONS


@pytest.fixture
def lab() -> Iterator[LabServer]:
    server = LabServer(LESSONS, "pid_terms", port=0, render_processes=0)
    yield server
    server.stop()


def scripts(tab: ProtocolClient) -> list[str]:
    return [m["source"] for m in tab.messages("RunJavascriptMessage")]


def token_of(tab: ProtocolClient) -> str:
    """The token in the script that asks the "page" for its address."""
    message = tab.wait_for(
        lambda m: m.get("type") == "RunJavascriptMessage" and "robot-lab/link" in m["source"]
    )
    match = re.search(r'token: "([^"]+)"', message["source"])
    assert match is not None, message["source"]
    return match.group(1)


def answer(server: LabServer, token: str, page_query: str) -> int:
    """What the page's script does: report its ``location.search``."""
    fields = urllib.parse.urlencode({"token": token, "query": page_query})
    try:
        with urllib.request.urlopen(f"{server.url}/{ROUTE}?{fields}", timeout=10) as response:
            return int(response.status)
    except urllib.error.HTTPError as error:
        return error.code


def only_session(server: LabServer) -> LessonSession:
    wait_until(lambda: len(server.sessions) == 1, 30, "the tab's session")
    (session,) = server.sessions.values()
    return session


def address_bar_queries(tab: ProtocolClient) -> list[str]:
    """The queries the server put into the tab's address bar, in order."""
    found = [re.search(r"new URLSearchParams\((\"[^\"]*\")\);", s) for s in scripts(tab)]
    return [json.loads(m.group(1)) for m in found if m is not None and "replaceState" in m.string]


def test_a_page_asking_for_a_lesson_and_values_starts_there_clamped_and_is_told(lab) -> None:
    with ProtocolClient(lab.url, origin=lab.url) as tab:
        token = token_of(tab)
        query = "?lesson=lqr_arm2&log10_q_angle=1.5&log10_r_torque=99&warp=1"
        assert answer(lab, token, query) == http.HTTPStatus.NO_CONTENT
        session = only_session(lab)
        assert session.lesson.name == "lqr_arm2"
        params = session.params
        assert params.log10_q_angle == 1.5
        assert params.log10_r_torque == 2.0, "99 is clamped into the range of log10 R"
        note = tab.wait_for(lambda m: m.get("type") == "NotificationShowMessage")
        body = note["props"]["body"]
        assert "log10_r_torque = `99` is outside" in body and "has no parameter `warp`" in body
        link = "[Link to this setup](?lesson=lqr_arm2&log10_q_angle=1.5&log10_r_torque=2)"
        tab.wait_for(lambda m: link in str(m.get("updates", {}).get("_markdown")))
        wait_until(lambda: address_bar_queries(tab) != [], 10, "the address bar's link")
        assert address_bar_queries(tab)[-1] == "lesson=lqr_arm2&log10_q_angle=1.5&log10_r_torque=2"
        assert answer(lab, token, "?lesson=lqr") == http.HTTPStatus.NOT_FOUND, "answered once"


def test_a_slider_change_moves_the_tabs_address_and_link_along(lab) -> None:
    with ProtocolClient(lab.url, origin=lab.url) as tab:
        assert answer(lab, token_of(tab), "?kp=40") == http.HTTPStatus.NO_CONTENT
        session = only_session(lab)
        assert session.params.kp == 40.0
        tab.send_gui_value(tab.gui_uuid("Kp ["), 55.0)
        wait_until(lambda: session.params.kp == 55.0, 10, "Kp = 55")
        wait_until(
            lambda: address_bar_queries(tab)[-1:] == ["lesson=pid_terms&kp=55"],
            10,
            "the address with Kp = 55",
        )


def test_a_script_without_origin_is_not_asked_and_opens_the_default_lesson_at_once(lab) -> None:
    with ProtocolClient(lab.url) as tab:
        session = only_session(lab)
        assert session.lesson.name == "pid_terms"
        assert session.params == LESSONS["pid_terms"].default_params()
        assert not any("robot-lab/link" in source for source in scripts(tab)), "not asked"


def test_an_address_that_comes_late_opens_its_lesson_when_it_comes(lab, monkeypatch) -> None:
    monkeypatch.setattr(app, "LINK_WAIT_S", 0.05)
    with ProtocolClient(lab.url, origin=lab.url) as tab:
        token = token_of(tab)
        first = only_session(lab)
        assert first.lesson.name == "pid_terms", "the default lesson opens meanwhile"
        assert answer(lab, token, "?lesson=lqr&log10_q_angle=3") == http.HTTPStatus.NO_CONTENT
        wait_until(lambda: [s.lesson.name for s in lab.sessions.values()] == ["lqr"], 30, "lqr")
        (late,) = lab.sessions.values()
        assert late.params.log10_q_angle == 3.0
        picker = tab.gui_uuid("Lesson")
        tab.wait_for(
            lambda m: (
                m.get("uuid") == picker
                and m.get("updates", {}).get("value") == LESSONS["lqr"].title
            )
        )


def test_an_answer_for_no_tab_or_of_the_wrong_shape_is_refused(lab) -> None:
    assert answer(lab, "made-up", "?lesson=lqr") == http.HTTPStatus.NOT_FOUND
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(f"{lab.url}/{ROUTE}?token=a&token=b", timeout=10)
    assert refused.value.code == http.HTTPStatus.BAD_REQUEST


def test_address_updates_in_quick_succession_are_coalesced_into_one_trailing_update() -> None:
    calls: list[float] = []
    coalesced = Coalesced(lambda: calls.append(time.monotonic()), period_s=0.3)
    coalesced()
    assert len(calls) == 1, "the first update goes out at once"
    for _ in range(50):
        coalesced()
    assert len(calls) == 1, "the next ones wait for the end of the period"
    wait_until(lambda: len(calls) == 2, 5, "the trailing update")
    assert calls[1] - calls[0] >= 0.29
    time.sleep(0.5)
    assert len(calls) == 2, "fifty calls, one trailing update"


def test_a_tab_that_leaves_while_its_address_is_awaited_frees_the_wait_and_its_token() -> None:
    import http
    import threading
    import time
    from types import SimpleNamespace

    from lab.server.page_link import PageLinks

    late: list[tuple[int, str]] = []
    links = PageLinks(lambda client_id, query: late.append((client_id, query)))
    token = links.ask(SimpleNamespace(client_id=7))  # type: ignore[arg-type]
    waited: list[str | None] = []
    waiter = threading.Thread(target=lambda: waited.append(links.wait(token, 30.0)))
    started = time.perf_counter()
    waiter.start()
    time.sleep(0.2)  # (so that forget finds the wait under way, not before it)
    links.forget(7)
    waiter.join(5.0)
    assert not waiter.is_alive() and time.perf_counter() - started < 5.0, "the wait ends at once"
    assert waited == [None], "a tab that left has no address"
    assert links.answer(f"token={token}&query=%3Flesson%3Dlqr") == http.HTTPStatus.NOT_FOUND
    assert late == [], "and nothing is opened for it"
