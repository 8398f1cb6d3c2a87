"""A lab served with --present: only its two tokens open it; a follower sees the presenter's
arm, values and report live and can change none of them; "Try it myself" gives it a sandbox
with the presenter's values; the presenter's Class tab lists the class and the challenges each
sandbox passed; followers hold no simulation and no place."""

from __future__ import annotations

import csv
import io
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from helpers import wait_until
from test_access_token import get, handshake

from lab.server.app import LabServer
from lab.server.classroom import (
    CSV_COLUMNS,
    MAX_NAME_CHARS,
    NAME_LABEL,
    ClassTokens,
    Roster,
    clean_name,
)
from lab.server.follower import TRY_IT_LABEL, WAITING_TEXT, FollowerView
from lab.server.panels.report_view import REPORT_IMAGE_LABEL
from lab.server.protocol_client import ProtocolClient
from lab.server.session import LessonSession
from lessons import LESSONS

#: pid_terms values that pass "No sag without a model" (the lesson's own run says so below).
NO_SAG = {"kp": LESSONS["pid_terms"].default_params().kp, "ki": 40.0, "kd": 4.0}
NO_SAG_TITLE = "No sag without a model"


@pytest.fixture(scope="module")
def lab() -> Iterator[LabServer]:
    server = LabServer(LESSONS, "pid_terms", port=0, render_processes=0, present=True)
    yield server
    server.stop()


@pytest.fixture(scope="module")
def presenter(lab: LabServer) -> Iterator[ProtocolClient]:
    with ProtocolClient(lab.url) as client:
        wait_until(lambda: lab.presenter_session() is not None, what="the presenter's session")
        yield client


def the_session(lab: LabServer) -> LessonSession:
    session = lab.presenter_session()
    assert session is not None
    return session


def follow(lab: LabServer, before: set[int]) -> tuple[int, FollowerView]:
    """The follower that connected after ``before``, once it mirrors the presenter."""
    wait_until(lambda: set(lab.followers) - before, what="a follower tab")
    (client_id,) = set(lab.followers) - before
    follower = lab.followers[client_id]
    wait_until(
        lambda: follower.following is not None and follower.following is lab.presenter_session(),
        what="the mirror",
    )
    return client_id, follower


def markdown_with(text: str) -> Callable[[dict[str, Any]], bool]:
    """A predicate: a message that sets a markdown widget to something containing ``text``."""
    return lambda m: text in str((m.get("updates") or {}).get("_markdown", ""))


def labelled(client: ProtocolClient, prefix: str) -> list[dict[str, Any]]:
    return [
        m
        for m in client.messages()
        if str((m.get("props") or {}).get("label") or "").startswith(prefix)
    ]


def test_a_present_lab_refuses_every_request_without_one_of_its_two_tokens(
    lab: LabServer,
) -> None:
    assert lab.classroom is not None and lab.follower_url is not None
    presenter, follower = lab.classroom.presenter, lab.classroom.follower
    assert presenter.value != follower.value
    assert lab.url.endswith(presenter.query()) and lab.follower_url.endswith(follower.query())
    assert get(lab, "/").status == 403, "a --present lab needs a token even on loopback"
    assert get(lab, "/?token=not-the-token-of-this-lab").status == 403
    assert get(lab, f"/?{presenter.query()}").status == 200
    assert get(lab, f"/?{follower.query()}").status == 200
    assert handshake(lab) == 403
    assert handshake(lab, "?token=not-the-token-of-this-lab") == 403
    assert handshake(lab, f"?{follower.query()}") == 101
    assert handshake(lab, "", cookie=f"{follower.cookie_name}={follower.value}") == 101


def test_a_follower_mirrors_the_presenters_arm_values_and_report(
    lab: LabServer, presenter: ProtocolClient
) -> None:
    session = the_session(lab)
    with ProtocolClient(lab.follower_url or "") as follower_tab:
        _, follower = follow(lab, set())
        assert lab.sessions.keys() == {presenter_id(lab)}, "a follower runs no simulation"
        start = len(follower_tab.received)
        time.sleep(1.0)
        poses = [
            m
            for m in follower_tab.received[start:]
            if m.get("type") == "SceneNodeUpdateMessage" and m.get("name") == "/bodies/link/group0"
        ]
        assert len(poses) >= 20, f"{len(poses)} arm poses in 1 s"
        kp = labelled(follower_tab, "Kp [")[-1]
        assert kp["value"] == session.params.kp
        disabled = [
            m
            for m in follower_tab.messages("GuiUpdateMessage")
            if m["uuid"] == kp["uuid"] and m["updates"].get("disabled") is True
        ]
        assert disabled, "the follower's slider is greyed out"
        image = labelled(follower_tab, REPORT_IMAGE_LABEL)[-1]
        start = len(follower_tab.received)
        presenter.send_gui_value(presenter.gui_uuid("Kp ["), 31.0)
        follower_tab.wait_for(
            lambda m: (
                m.get("type") == "GuiUpdateMessage"
                and m["uuid"] == kp["uuid"]
                and m["updates"].get("value") == 31.0
            ),
            start=start,
        )
        follower_tab.wait_for(
            lambda m: (
                m.get("type") == "GuiUpdateMessage"
                and m["uuid"] == image["uuid"]
                and "_data" in m["updates"]
            ),
            start=start,
            timeout_s=20.0,
        )
        wait_until(
            lambda: (
                session.tab.report.last is not None
                and session.tab.report.last.run.params.kp == 31.0
            ),
            what="the presenter's report of Kp = 31",
        )
        wait_until(
            lambda: (
                follower.following is session
                and follower.frames > 0
                and session.tab.report.last is not None
                and session.tab.report.last.run.params.kp == 31.0
            ),
            what="the mirrored report",
        )


def test_the_presenters_reset_resets_what_every_follower_sees(
    lab: LabServer, presenter: ProtocolClient
) -> None:
    session = the_session(lab)
    with ProtocolClient(lab.follower_url or "") as follower_tab:
        _, follower = follow(lab, set())
        wait_until(lambda: session.simulation.time_s > 2.0, what="2 s of the presenter's arm")
        start = len(follower_tab.received)
        presenter.click_button(presenter.gui_uuid("Run"), "Reset")
        follower_tab.wait_for(
            markdown_with("Following the presenter: t = 0."),
            start=start,
        )
        assert follower.following is session


def presenter_id(lab: LabServer) -> int:
    session = the_session(lab)
    return next(cid for cid, s in lab.sessions.items() if s is session)


def test_what_a_follower_sends_changes_nothing_of_the_presenters(
    lab: LabServer, presenter: ProtocolClient
) -> None:
    session = the_session(lab)
    before = session.params
    with ProtocolClient(lab.follower_url or "") as follower_tab:
        _, follower = follow(lab, set())
        own_kp = labelled(follower_tab, "Kp [")[-1]["uuid"]
        start = len(follower_tab.received)
        follower_tab.send_gui_value(own_kp, 5.0)  # its own (greyed) slider
        follower_tab.send_gui_value(presenter.gui_uuid("Kp ["), 5.0)  # the presenter's
        picker = [m for m in labelled(follower_tab, "Lesson") if m["props"]["label"] == "Lesson"]
        follower_tab.send_gui_value(picker[-1]["uuid"], LESSONS["lqr"].title)
        wait_until(lambda: follower.refused >= 1, what="the refusal")
        follower_tab.wait_for(  # its slider is put back to the presenter's value
            lambda m: (
                m.get("type") == "GuiUpdateMessage"
                and m["uuid"] == own_kp
                and m["updates"].get("value") == before.kp
            ),
            start=start,
        )
        time.sleep(0.5)
        assert session.params == before
        assert lab.presenter_session() is session
        assert follower.following is session, "a pick of another lesson is refused"


def test_try_it_myself_gives_a_sandbox_with_the_presenters_values_and_the_class_sees_its_passes(
    lab: LabServer, presenter: ProtocolClient
) -> None:
    session = the_session(lab)
    for name, value in NO_SAG.items():
        presenter.send_gui_value(presenter.gui_uuid(f"{name[0].upper()}{name[1:]} ["), value)
    wait_until(lambda: all(getattr(session.params, k) == v for k, v in NO_SAG.items()))
    with ProtocolClient(lab.follower_url or "") as follower_tab:
        client_id, _ = follow(lab, set())
        follower_tab.send_gui_value(labelled(follower_tab, NAME_LABEL)[-1]["uuid"], "Ada *L*|")
        follower_tab.click_button(follower_tab.gui_uuid(TRY_IT_LABEL))
        wait_until(lambda: client_id in lab.sessions, what="the sandbox")
        sandbox = lab.sessions[client_id]
        assert sandbox is not session and client_id not in lab.followers
        assert sandbox.lesson.name == session.lesson.name
        assert sandbox.params == session.params, "it starts from the presenter's values"
        wait_until(lambda: sandbox.tab.report.last is not None, timeout_s=30.0, what="its report")
        report = sandbox.tab.report.last
        assert report is not None
        passed = [c.title for c in report.run.challenges if c.passed]
        assert NO_SAG_TITLE in passed, "the lesson's own run passes it with these values"
        wait_until(
            lambda: any(s.passed.get("pid_terms") == passed for s in lab.roster.students()),
            what="the roster",
        )
        (student,) = [s for s in lab.roster.students() if s.role == "sandbox"]
        assert student.name == "Ada L"
        table = presenter.wait_for(
            lambda m: (
                m.get("type") == "GuiUpdateMessage"
                and f"| Ada L | pid_terms | {NO_SAG_TITLE}"
                in str(m["updates"].get("_markdown", ""))
            ),
            timeout_s=10.0,
        )
        assert "1 trying it themselves" in table["updates"]["_markdown"]
        rows = list(csv.DictReader(io.StringIO(lab.roster.csv())))
        assert {"name": "Ada L", "lesson": "pid_terms", "challenge_passed": NO_SAG_TITLE} in [
            {k: row[k] for k in ("name", "lesson", "challenge_passed")} for row in rows
        ]
    wait_until(lambda: client_id not in lab.sessions, what="the sandbox's close")


def test_followers_follow_the_presenters_switch_to_another_lesson(
    lab: LabServer, presenter: ProtocolClient
) -> None:
    with ProtocolClient(lab.follower_url or "") as follower_tab:
        _, follower = follow(lab, set())
        start = len(follower_tab.received)
        presenter.send_gui_value(presenter.gui_uuid("Lesson"), LESSONS["lqr"].title)
        wait_until(
            lambda: follower.following is not None and follower.following.lesson.name == "lqr",
            timeout_s=20.0,
            what="the follower on the new lesson",
        )
        follower_tab.wait_for(
            markdown_with(LESSONS["lqr"].title),
            start=start,
        )
        presenter.send_gui_value(presenter.gui_uuid("Lesson"), LESSONS["pid_terms"].title)
        wait_until(
            lambda: (
                follower.following is not None and follower.following.lesson.name == "pid_terms"
            ),
            timeout_s=20.0,
        )


def test_followers_hold_no_place_and_a_full_lab_refuses_try_it_with_a_message() -> None:
    server = LabServer(
        LESSONS, "pid_terms", port=0, render_processes=0, present=True, max_sessions=1
    )
    try:
        with ProtocolClient(server.url):
            wait_until(lambda: server.presenter_session() is not None)
            with (
                ProtocolClient(server.follower_url or "") as first,
                ProtocolClient(server.follower_url or ""),
            ):
                wait_until(lambda: len(server.followers) == 2, what="two followers")
                first.click_button(first.gui_uuid(TRY_IT_LABEL))
                first.wait_for(
                    lambda m: (
                        m.get("type") == "NotificationShowMessage"
                        and "full" in str(m.get("props", {}).get("title", ""))
                    ),
                )
                assert len(server.sessions) == 1 and len(server.followers) == 2
    finally:
        server.stop()


def test_a_follower_without_a_presenter_waits_and_then_follows() -> None:
    server = LabServer(LESSONS, "pid_terms", port=0, render_processes=0, present=True)
    try:
        with ProtocolClient(server.follower_url or "") as follower_tab:
            follower_tab.wait_for(markdown_with(WAITING_TEXT[:20]))
            with ProtocolClient(server.url):
                _, follower = follow(server, set())
                assert follower.frames >= 0
    finally:
        server.stop()


def test_a_followers_experiments_show_the_presenters_result_and_cannot_be_run() -> None:
    import dataclasses

    from helpers import counting_experiment_draw, counting_experiment_run

    from lab.lesson import Experiment

    experiment = Experiment(
        "double", "Double Kp", "Doubles Kp.", counting_experiment_run, counting_experiment_draw
    )
    lesson = dataclasses.replace(LESSONS["pid_terms"], experiments=(experiment,))
    server = LabServer({"pid_terms": lesson}, "pid_terms", port=0, render_processes=0, present=True)
    try:
        with ProtocolClient(server.url) as presenter_tab:
            wait_until(lambda: server.presenter_session() is not None)
            with ProtocolClient(server.follower_url or "") as follower_tab:
                _, follower = follow(server, set())
                follower_button = labelled(follower_tab, "Run: Double Kp")[-1]["uuid"]
                follower_tab.send_gui_value(follower_button, True)
                time.sleep(0.5)
                session = the_session(server)
                assert session.tab.experiments is not None
                assert "double" not in session.tab.experiments.results, "refused"
                mirrored = follower._mirror.layout.experiments if follower._mirror else None
                assert mirrored is not None and mirrored.results == {}, "nor run in its tab"
                presenter_tab.send_gui_value(presenter_tab.gui_uuid("Run: Double Kp"), True)
                wait_until(lambda: "double" in session.tab.experiments.results, 30)
                twice = 2 * session.params.kp
                follower_tab.wait_for(markdown_with(f"**{twice:g}**"))
                mine = follower.following
                assert mine is session
    finally:
        server.stop()


def test_a_name_keeps_only_letters_digits_and_plain_punctuation() -> None:
    assert clean_name("  Ada   *Lovelace*  ") == "Ada Lovelace"
    assert clean_name("=HYPERLINK(evil)") == "HYPERLINKevil"
    assert clean_name("-1+2") == "12", "no CSV formula sign leads"
    assert clean_name("<script>|x|") == "scriptx"
    assert clean_name("Ünal O'Brien-Smith") == "Ünal O'Brien-Smith"
    assert clean_name(42) == ""
    assert len(clean_name("x" * 500)) == MAX_NAME_CHARS


def test_a_tabs_role_comes_from_its_token_and_whether_its_address_names_a_lesson() -> None:
    from lab.server.access_token import AccessToken

    tokens = ClassTokens(AccessToken("p" * 20, 1), AccessToken("f" * 20, 1))
    assert tokens.role_of(f"?token={'p' * 20}", "") == "presenter"
    assert tokens.role_of(None, f"token={'p' * 20}") == "presenter", "a script's URL"
    assert tokens.role_of(f"?token={'f' * 20}", f"token={'p' * 20}") == "follower"
    assert tokens.role_of(f"?lesson=lqr&token={'f' * 20}", "") == "sandbox"
    assert tokens.role_of(None, f"lesson=lqr&token={'f' * 20}") == "sandbox"
    assert tokens.role_of("", "") == "follower", "least privilege"


def test_the_class_csv_has_a_row_per_pass_and_one_for_a_tab_without() -> None:
    from lab.lesson import LessonRun  # noqa: F401  (the type record() reads)

    roster = Roster()
    roster.join(1, "sandbox")
    roster.join(2, "follower")
    roster.set_lesson(1, "lqr")

    class Run:
        challenges = (
            type("C", (), {"title": "A", "passed": True})(),
            type("C", (), {"title": "B", "passed": False})(),
        )

    roster.record(1, "lqr", Run())  # type: ignore[arg-type]
    roster.record(1, "lqr", Run())  # type: ignore[arg-type]
    rows = list(csv.reader(io.StringIO(roster.csv())))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert rows[1:] == [
        ["tab 1", "", "sandbox", "lqr", "lqr", "A"],
        ["tab 2", "", "follower", "", "", ""],
    ]
    assert "| tab 1 | lqr | A |" in roster.markdown()
    roster.leave(1)
    assert [s.label for s in roster.students()] == ["tab 2"]


def test_serve_present_prints_a_presenter_link_and_a_follower_link() -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "lab", "serve", "--present", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines: list[str] = []
    try:
        assert process.stdout is not None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not any("you present" in x for x in lines):
            line = process.stdout.readline()
            if not line:
                break
            lines.append(line)
    finally:
        process.terminate()
        process.wait(20)
    text = "".join(lines)
    assert "the class opens http://127.0.0.1:" in text and "?token=" in text
    follower_line = next(x for x in lines if "the class opens" in x)
    presenter_line = next(x for x in lines if "you present" in x)
    token = follower_line.split("?token=")[1].split()[0]
    assert token not in presenter_line, "two different tokens"


def test_the_projector_flag_is_a_flag_of_the_tab_not_a_parameter_or_a_note() -> None:
    from lab.links import read_link, wants_projector

    assert wants_projector("?projector=1") and wants_projector("lesson=lqr&projector=true")
    assert not wants_projector("projector=0") and not wants_projector(None)
    link = read_link("?lesson=lqr&projector=1", LESSONS, "pid_terms")
    assert link.lesson == "lqr" and link.notes == ()


def test_a_follower_sees_the_payload_the_presenter_picks_up_and_the_presenters_camera() -> None:
    server = LabServer(LESSONS, "computed_torque", port=0, render_processes=0, present=True)
    try:
        with ProtocolClient(server.url) as presenter_tab:
            wait_until(lambda: server.presenter_session() is not None)
            with ProtocolClient(server.follower_url or "") as follower_tab:
                follow(server, set())
                start = len(follower_tab.received)
                presenter_tab.click_button(presenter_tab.gui_uuid("Now"), "Pick up 1 kg")
                follower_tab.wait_for(
                    lambda m: (
                        m.get("type") == "IcosphereMessage"
                        and str(m.get("name", "")).startswith("/markers/")
                    ),
                    start=start,
                    timeout_s=20.0,
                )
                session = the_session(server)
                position, _ = LESSONS["computed_torque"].camera_for(session.params)
                camera = [
                    m
                    for m in follower_tab.messages()
                    if "position" in m and m.get("type", "").startswith("SetCamera")
                ]
                assert camera and tuple(camera[-1]["position"]) == pytest.approx(position)
    finally:
        server.stop()


def test_a_projector_tab_gets_its_report_drawn_with_the_projectors_larger_text(
    lab: LabServer,
) -> None:
    from helpers import differing_px

    from lab.server.frame import PROJECTOR_TEXT_SCALE
    from lab.server.report import render_report

    url = f"{lab.follower_url}&lesson=pid_terms&projector=1"
    before = set(lab.sessions)
    with ProtocolClient(url):
        wait_until(lambda: set(lab.sessions) - before, what="the projector sandbox")
        (sandbox,) = [lab.sessions[c] for c in set(lab.sessions) - before]
        wait_until(lambda: sandbox.tab.report.last is not None, timeout_s=30.0, what="its report")
        report = sandbox.tab.report.last
        assert report is not None
        lesson, params = sandbox.lesson, report.run.params
        _, large = render_report(lesson, params, PROJECTOR_TEXT_SCALE)
        _, normal = render_report(lesson, params, 1.0)
        assert report.image.shape == large.shape == normal.shape
        assert differing_px(report.image, large) < 100
        assert differing_px(report.image, normal) > 2000, "its text is larger than a normal tab's"
