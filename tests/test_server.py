"""A real lab server on port 0, driven by protocol-level clients (browsers without a browser)."""

from __future__ import annotations

import dataclasses
import math
import socket
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
import viser._messages as viser_messages
from helpers import wait_until

from lab.controllers.base import Command
from lab.errors import LabError
from lab.server.app import LabServer, is_loopback
from lab.server.panels.report_view import REPORT_IMAGE_LABEL
from lab.server.protocol_client import ProtocolClient
from lab.server.session import LessonSession
from lessons import LESSONS


@pytest.fixture
def two_tabs(
    server: LabServer,
) -> Iterator[tuple[ProtocolClient, LessonSession, ProtocolClient, LessonSession]]:
    before = set(server.sessions)
    first = ProtocolClient(server.url)
    wait_until(lambda: len(set(server.sessions) - before) == 1, what="the first tab's session")
    (first_id,) = set(server.sessions) - before
    second = ProtocolClient(server.url)
    wait_until(lambda: len(set(server.sessions) - before) == 2, what="the second tab's session")
    (second_id,) = set(server.sessions) - before - {first_id}
    sessions = server.sessions
    yield first, sessions[first_id], second, sessions[second_id]
    first.close()
    second.close()
    wait_until(
        lambda: first_id not in server.sessions and second_id not in server.sessions,
        what="sessions to close",
    )


def gui_updates(client: ProtocolClient, uuid: str) -> list[dict]:
    return [m for m in client.messages("GuiUpdateMessage") if m["uuid"] == uuid]


def test_server_binds_loopback_by_default_and_reports_its_port(server: LabServer) -> None:
    assert server.host == "127.0.0.1"
    assert server.port > 0 and server.url == f"http://127.0.0.1:{server.port}"
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.10")


def test_a_busy_port_is_a_clear_error_not_a_silent_switch() -> None:
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        with pytest.raises(LabError, match=f"port {port} .* busy"):
            LabServer(LESSONS, "pid_terms", port=port)


def test_an_unknown_default_lesson_is_refused_before_binding() -> None:
    with pytest.raises(LabError, match="unknown lesson 'nope'"):
        LabServer(LESSONS, "nope", port=0)


def test_each_tab_gets_its_own_session_simulation_and_arm(two_tabs) -> None:
    first, first_session, second, second_session = two_tabs
    assert first_session is not second_session
    assert first_session.simulation is not second_session.simulation
    assert first_session.simulation.data is not second_session.simulation.data
    wait_until(
        lambda: first_session.stats.frames > 5 and second_session.stats.frames > 5, what="frames"
    )
    # Both tabs receive pose updates for their own arm.
    for client in (first, second):
        wait_until(
            lambda c=client: len(c.messages("SceneNodeUpdateMessage")) > 5, what="pose updates"
        )


def test_a_slider_in_one_tab_changes_only_that_tabs_simulation(two_tabs) -> None:
    first, first_session, second, second_session = two_tabs
    target = first.gui_uuid("target")
    first.send_gui_value(target, -1.5)
    wait_until(lambda: first_session.params.target_rad == -1.5, what="the first tab's target")
    wait_until(
        lambda: first_session.simulation.q_rad[0] < -0.5, timeout_s=10, what="the first arm to move"
    )
    assert second_session.params.target_rad == pytest.approx(
        LESSONS["pid_terms"].default_params().target_rad
    )
    second_q = second_session.simulation.q_rad[0]
    assert second_q > -0.1, (
        f"the second tab's arm moved with the first tab's slider: q = {second_q:.2f} rad"
    )
    assert not any(m["updates"].get("value") == -1.5 for m in second.messages("GuiUpdateMessage"))


@pytest.mark.parametrize(
    ("sent", "expected"),
    [(1e9, 200.0), (-5.0, 0.0), (float("inf"), 20.0), (float("nan"), 20.0)],
)
def test_out_of_range_and_non_finite_slider_values_are_clamped_or_refused(
    two_tabs, sent: float, expected: float
) -> None:
    first, first_session, _, second_session = two_tabs
    kp = first.gui_uuid("Kp")
    first.send_gui_value(kp, sent)
    wait_until(
        lambda: (
            any(m["updates"].get("value") == expected for m in gui_updates(first, kp))
            or first_session.params.kp == expected
        ),
        what=f"Kp to settle at {expected}",
    )
    time.sleep(0.2)
    assert first_session.params.kp == expected, (
        f"sent Kp = {sent}; the server should use {expected}"
    )
    assert math.isfinite(first_session.params.kp)
    assert second_session.params.kp == 20.0


def test_a_string_for_a_slider_does_not_break_the_server(two_tabs) -> None:
    first, first_session, _, _ = two_tabs
    kp = first.gui_uuid("Kp")
    first.send_gui_value(kp, "import os; os.system('echo pwned')")
    first.send_gui_value(kp, 35.0)
    wait_until(lambda: first_session.params.kp == 35.0, what="a valid value after garbage")


def test_a_slider_change_sends_a_new_report_image(two_tabs) -> None:
    first, first_session, _, _ = two_tabs
    wait_until(lambda: first_session.stats.reports >= 1, what="the first report")
    image = first.wait_for(
        lambda m: (
            m.get("type") == "GuiImageMessage" and m["props"].get("label") == REPORT_IMAGE_LABEL
        )
    )
    reports_before = first_session.stats.reports
    start = len(first.received)
    first.send_gui_value(first.gui_uuid("Kd"), 3.0)
    first.wait_for(
        lambda m: (
            m.get("type") == "GuiUpdateMessage"
            and m["uuid"] == image["uuid"]
            and "_data" in m["updates"]
        ),
        start=start,
    )
    wait_until(lambda: first_session.stats.reports > reports_before, what="the report counter")
    assert first_session.tab.report.last is not None
    assert first_session.tab.report.last.run.params.kd == 3.0


def test_a_diverging_live_loop_is_reset_and_only_that_user_is_told(two_tabs) -> None:
    first, first_session, second, second_session = two_tabs

    class Exploding:
        dt_s = 0.001

        def reset(self) -> None:
            pass

        def compute(self, observation):
            return Command(tau=np.array([math.nan]))

    first_session.simulation.controller = Exploding()
    note = first.wait_for(lambda m: m.get("type") == "NotificationShowMessage", timeout_s=10)
    assert "unstable" in note["props"]["title"].lower()
    assert "NaN" in note["props"]["body"]
    wait_until(lambda: first_session.stats.divergences == 1, what="the divergence counter")
    assert not isinstance(first_session.simulation.controller, Exploding), (
        "the reset should restore the lesson's controller"
    )
    frames = first_session.stats.frames
    wait_until(
        lambda: first_session.stats.frames > frames + 5,
        what="the loop to keep running after the reset",
    )
    assert np.all(np.isfinite(first_session.simulation.q_rad))
    assert second_session.stats.divergences == 0
    assert not second.messages("NotificationShowMessage")


def test_the_share_tunnel_cannot_be_requested_by_a_client(two_tabs, server: LabServer) -> None:
    first, _, _, _ = two_tabs
    first.send(viser_messages.ShareUrlRequest())
    time.sleep(0.5)
    assert server.viser._share_tunnel is None


def test_the_data_download_sends_the_last_runs_csv(two_tabs) -> None:
    first, first_session, _, _ = two_tabs
    wait_until(lambda: first_session.tab.report.last is not None, what="a report")
    buttons = first.wait_for(
        lambda m: m.get("type") == "GuiButtonGroupMessage" and "Data (CSV)" in m["props"]["options"]
    )
    first.send_gui_value(buttons["uuid"], "Data (CSV)")
    start = first.wait_for(lambda m: m.get("type") == "FileTransferStartDownload")
    assert start["filename"] == "pid_terms_run.csv"


def test_unstable_gains_from_the_browser_reset_the_arm_and_explain_why(two_tabs) -> None:
    first, first_session, second, _ = two_tabs
    first.send_gui_value(first.gui_uuid("Ki"), 400.0)  # violates (b + Kd)·Kp > I·Ki
    note = first.wait_for(lambda m: m.get("type") == "NotificationShowMessage", timeout_s=20)
    assert "unstable" in note["props"]["body"]
    assert first_session.stats.divergences >= 1
    assert first_session.params.ki == 400.0, "the user's setting is kept; only the arm is reset"
    assert not second.messages("NotificationShowMessage")


def test_a_sweep_from_the_browser_shows_progress_and_a_figure(two_tabs) -> None:
    first, first_session, _, _ = two_tabs
    first.send_gui_value(first.gui_uuid("points"), 3)
    wait_until(lambda: first_session.tab.sweep.points.value == 3, what="the sweep to have 3 points")
    start = len(first.received)
    first.send_gui_value(first.gui_uuid("Run sweep"), True)
    progress = first.wait_for(lambda m: m.get("type") == "GuiProgressBarMessage")
    first.wait_for(
        lambda m: (
            m.get("type") == "GuiUpdateMessage"
            and m["uuid"] == progress["uuid"]
            and m["updates"].get("value") == 100.0
        ),
        timeout_s=30,
        start=start,
    )
    first.wait_for(
        lambda m: (
            m.get("type") == "GuiUpdateMessage"
            and "Done: 3 runs" in str(m["updates"].get("_markdown", ""))
        ),
        timeout_s=30,
        start=start,
    )


def test_picking_another_lesson_rebuilds_the_tab_around_it() -> None:
    import dataclasses

    pid = LESSONS["pid_terms"]
    twin = dataclasses.replace(pid, name="pid_twin", title="PID twin")
    lab_server = LabServer(
        {"pid_terms": pid, "pid_twin": twin}, "pid_terms", port=0, render_processes=0
    )
    try:
        with ProtocolClient(lab_server.url) as tab:
            wait_until(lambda: len(lab_server.sessions) == 1, what="the session")
            (client_id,) = lab_server.sessions
            before = lab_server.sessions[client_id]
            tab.send_gui_value(tab.gui_uuid("Lesson"), "PID twin")
            wait_until(
                lambda: lab_server.sessions.get(client_id) not in (None, before),
                what="a new session",
            )
            after = lab_server.sessions[client_id]
            assert after.lesson.name == "pid_twin"
            assert after.simulation is not before.simulation
            wait_until(lambda: after.stats.reports >= 1, what="the new lesson's first report")
            assert before._stop.is_set(), "the old lesson's threads must stop"
    finally:
        lab_server.stop()


@pytest.fixture(scope="module")
def every_lesson_server() -> Iterator[LabServer]:
    """One server, and so one render process, for every lesson's tab: a server of its own per
    lesson spent ~4 s of each case starting its render process before the first report."""
    lab_server = LabServer(LESSONS, "pid_terms", port=0)
    try:
        yield lab_server
    finally:
        lab_server.stop()


@pytest.mark.parametrize("lesson_name", list(LESSONS))
def test_every_lesson_builds_its_controls_in_a_tab_and_reacts_to_a_value_change(
    every_lesson_server: LabServer, lesson_name: str
) -> None:
    from lab.parameters import param_specs

    lesson = LESSONS[lesson_name]
    lab_server = every_lesson_server
    wait_until(lambda: not lab_server.sessions, what="the previous lesson's tab to close")
    lab_server.default_lesson = lesson_name  # what a new tab opens
    try:
        with ProtocolClient(lab_server.url) as tab:
            wait_until(lambda: len(lab_server.sessions) == 1, what=f"the {lesson_name} session")
            (session,) = lab_server.sessions.values()
            wait_until(lambda: session.stats.reports >= 1, 30, f"{lesson_name}'s first report")
            slider_labels = {m["props"]["label"] for m in tab.messages("GuiSliderMessage")}
            specs = param_specs(lesson.params_type)
            for spec in specs:
                if spec.kind == "float":
                    assert spec.display_label in slider_labels, (
                        f"{spec.name} has no slider in the tab"
                    )
                    assert spec.unit, f"the {spec.name} slider needs a unit in its label"
            spec = next(s for s in specs if s.kind == "float")
            value = spec.low + 0.37 * (spec.high - spec.low)
            value = round(value / spec.step) * spec.step
            reports = session.stats.reports
            tab.send_gui_value(tab.gui_uuid(spec.display_label), value)
            wait_until(
                lambda: getattr(session.params, spec.name) == pytest.approx(value),
                what=f"{spec.name} = {value}",
            )
            wait_until(lambda: session.stats.reports > reports, 30, f"a new {lesson_name} report")
            wait_until(lambda: session.stats.frames > 5, what="live frames")
            assert session.lesson.name == lesson_name, f"the tab opened {session.lesson.name}"
            assert np.all(np.isfinite(session.simulation.q_rad))
    finally:
        lab_server.default_lesson = "pid_terms"


@pytest.mark.parametrize("render_processes", [0, 1])
def test_an_experiment_runs_from_its_button_with_a_progress_bar(render_processes: int) -> None:
    import dataclasses

    from helpers import counting_experiment_draw, counting_experiment_run

    from lab.lesson import Experiment

    experiment = Experiment(
        "double", "Double Kp", "Doubles Kp.", counting_experiment_run, counting_experiment_draw
    )
    lesson = dataclasses.replace(LESSONS["pid_terms"], experiments=(experiment,))
    lab_server = LabServer(
        {"pid_terms": lesson}, "pid_terms", port=0, render_processes=render_processes
    )
    try:
        with ProtocolClient(lab_server.url) as tab:
            wait_until(lambda: len(lab_server.sessions) == 1, what="the session")
            (session,) = lab_server.sessions.values()
            start = len(tab.received)
            tab.send_gui_value(tab.gui_uuid("Run: Double Kp"), True)
            wait_until(
                lambda: "double" in session.tab.experiments.results, 30, "the experiment's result"
            )
            assert session.tab.experiments.results["double"] == {"twice_kp": 40.0}
            bar = session.tab.experiments.widgets["double"].progress

            def bar_updates() -> list[float]:
                return [
                    m["updates"]["value"]
                    for m in tab.messages()[start:]
                    if m.get("type") == "GuiUpdateMessage"
                    and m["uuid"] == bar._impl.uuid
                    and "value" in m["updates"]
                ]

            # The widgets' messages go out in viser's next send window, after the result is in.
            wait_until(lambda: 100.0 in bar_updates(), what="the progress bar to fill")
            updates = bar_updates()
            assert updates and updates[-1] == 100.0, f"the progress bar should end full: {updates}"
            assert updates == sorted(updates), f"progress must only grow: {updates}"
            assert "**40**" in session.tab.experiments.widgets["double"].result.content
    finally:
        lab_server.stop()


@pytest.mark.slow
@pytest.mark.parametrize("lesson_name", [n for n, lesson in LESSONS.items() if lesson.experiments])
def test_each_lessons_first_experiment_runs_from_its_button_in_the_render_process(
    lesson_name: str,
) -> None:
    experiment = LESSONS[lesson_name].experiments[0]
    lab_server = LabServer(LESSONS, lesson_name, port=0, render_processes=1)
    try:
        with ProtocolClient(lab_server.url) as tab:
            wait_until(lambda: len(lab_server.sessions) == 1, what="the session")
            (session,) = lab_server.sessions.values()
            tab.send_gui_value(tab.gui_uuid(f"Run: {experiment.title}"), True)
            wait_until(
                lambda: experiment.name in session.tab.experiments.results, 90, "the experiment"
            )
            widgets = session.tab.experiments.widgets[experiment.name]
            assert session.tab.experiments.results[experiment.name], "a summary came back"
            assert widgets.image.visible, "its figure is shown"
            assert "Could not run" not in widgets.result.content
            wait_until(lambda: session.stats.frames > 5, what="the live arm kept running")
    finally:
        lab_server.stop()


# -- a tab's lifecycle: nothing outlives its tab ----------------------------------------------------


def _threads_named(prefix: str) -> list[str]:
    return [t.name for t in threading.enumerate() if t.name.startswith(prefix)]


def _slow_first_build(lesson_name: str, server_box: list[LabServer]):  # type: ignore[no-untyped-def]
    """A lesson build that, the first time, waits until viser has dropped the tab that asked
    for it and its disconnect callback had time to run: a tab closed during its setup."""
    pid = LESSONS["pid_terms"]
    first, built = threading.Event(), threading.Event()

    def build(model, params):  # type: ignore[no-untyped-def]
        if first.is_set():
            return pid.build_simulation(model, params)
        first.set()
        wait_until(lambda: not server_box[0].viser.get_clients(), what="the tab to be gone")
        time.sleep(0.5)  # viser's pool runs the disconnect callback meanwhile
        simulation = pid.build_simulation(model, params)
        built.set()
        return simulation

    return dataclasses.replace(pid, name=lesson_name, build_simulation=build), first, built


def test_a_tab_closed_while_its_session_is_built_leaves_no_session_or_thread_behind() -> None:
    box: list[LabServer] = []
    lesson, building, built = _slow_first_build("pid_slow", box)
    lab_server = LabServer({"pid_slow": lesson}, "pid_slow", port=0, render_processes=0)
    box.append(lab_server)
    try:
        tab = ProtocolClient(lab_server.url)  # sends its camera message: viser connects it
        wait_until(building.is_set, what="the session build to start")
        tab.close()
        wait_until(built.is_set, what="the build to finish after the disconnect")
        time.sleep(2.0)  # the rest of the session's setup
        wait_until(lambda: not lab_server.sessions, what="no session left")
        wait_until(
            lambda: not _threads_named("sim-") and not _threads_named("report-pid_slow"),
            what=f"the session's threads to end: {_threads_named('sim-')}",
        )
    finally:
        lab_server.stop()


def test_tabs_that_close_right_after_connecting_all_go_back_to_no_sessions() -> None:
    lab_server = LabServer(LESSONS, "pid_terms", port=0, render_processes=0)
    try:
        for delay_s in [0.0, 0.01, 0.02, 0.05, 0.1, 0.2] * 2:
            tab = ProtocolClient(lab_server.url)
            time.sleep(delay_s)
            tab.close()
        wait_until(lambda: not lab_server.sessions, 20, f"no sessions: {lab_server.sessions}")
        wait_until(
            lambda: not _threads_named("sim-") and not _threads_named("report-"),
            20,
            "every session thread to end",
        )
    finally:
        lab_server.stop()


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_a_failing_controller_resets_the_arm_and_its_tab_is_told() -> None:
    lab_server = LabServer(LESSONS, "pid_terms", port=0, render_processes=0)

    class Broken:
        dt_s = 0.001

        def reset(self) -> None:
            pass

        def compute(self, observation):  # type: ignore[no-untyped-def]
            raise RuntimeError("a bug in a controller")

    try:
        with ProtocolClient(lab_server.url) as tab:
            wait_until(lambda: len(lab_server.sessions) == 1, what="the session")
            ((client_id, first),) = lab_server.sessions.items()
            first.simulation.controller = Broken()
            note = tab.wait_for(
                lambda m: (
                    m.get("type") == "NotificationShowMessage"
                    and "internal error" in m["props"]["title"]
                ),
                timeout_s=15,
            )
            assert "a bug in a controller" in note["props"]["body"]
            # The arm was rebuilt from the lesson (a working controller) and goes on.
            session = lab_server.sessions[client_id]
            assert not isinstance(session.simulation.controller, Broken)
            frames = session.stats.frames
            wait_until(lambda: session.stats.frames > frames + 5, what="the simulation to run")
            assert not session.failed
    finally:
        lab_server.stop()


def test_a_simulation_thread_that_keeps_failing_is_restarted_and_its_tab_told() -> None:
    lab_server = LabServer(LESSONS, "pid_terms", port=0, render_processes=0)

    def stuck(*args: object) -> int:
        raise RuntimeError("a frame that always fails")

    try:
        with ProtocolClient(lab_server.url) as tab:
            wait_until(lambda: len(lab_server.sessions) == 1, what="the session")
            ((client_id, first),) = lab_server.sessions.items()
            first._advance = stuck  # type: ignore[method-assign]
            note = tab.wait_for(
                lambda m: (
                    m.get("type") == "NotificationShowMessage"
                    and "restarted" in m["props"]["title"]
                ),
                timeout_s=20,
            )
            assert "internal error" in note["props"]["body"]
            wait_until(
                lambda: lab_server.sessions.get(client_id) not in (None, first),
                what="a new session for the tab",
            )
            second = lab_server.sessions[client_id]
            wait_until(lambda: second.stats.frames > 5, what="the new simulation to run")
    finally:
        lab_server.stop()


def test_message_events_of_the_lab_server_may_be_set_from_any_thread(server: LabServer) -> None:
    from lab.server.guards import LoopSafeEvent

    with ProtocolClient(server.url):
        wait_until(lambda: bool(server.viser.get_clients()), what="the tab")
        (client,) = server.viser.get_clients().values()
        buffers = [
            server.viser._websock_server._broadcast_buffer,
            client._websock_connection._state.message_buffer,
        ]
        assert all(isinstance(b.message_event, LoopSafeEvent) for b in buffers)


def test_a_loop_safe_event_set_from_another_thread_leaves_its_waiters_to_the_loop() -> None:
    """asyncio.Event.set() iterates the waiters that the loop adds and removes: from another
    thread that is the "deque mutated during iteration" that killed session threads."""
    import asyncio
    import collections

    from lab.server.guards import LoopSafeEvent

    iterated_on: list[int] = []

    class Watched(collections.deque):  # type: ignore[type-arg]
        def __iter__(self):  # type: ignore[no-untyped-def]
            iterated_on.append(threading.get_ident())
            return super().__iter__()

    loop = asyncio.new_event_loop()
    loop_thread = threading.Thread(target=loop.run_forever, daemon=True)
    loop_thread.start()
    try:
        event = LoopSafeEvent(loop)
        event._waiters = Watched()  # type: ignore[attr-defined]
        waiting = asyncio.run_coroutine_threadsafe(event.wait(), loop)
        wait_until(lambda: len(event._waiters) == 1, what="a waiter")  # type: ignore[attr-defined]
        event.set()  # from this (foreign) thread
        assert waiting.result(timeout=5) is True, "the waiter should wake"
        assert iterated_on and set(iterated_on) == {loop_thread.ident}, (
            "only the loop's thread may walk the waiters"
        )
    finally:
        loop.call_soon_threadsafe(loop.stop)
        loop_thread.join(5)
        loop.close()


def test_after_the_render_process_is_killed_the_next_report_comes_from_a_new_one() -> None:
    import os
    import signal

    lab_server = LabServer(LESSONS, "pid_terms", port=0, render_processes=1)
    try:
        with ProtocolClient(lab_server.url) as tab:
            wait_until(lambda: len(lab_server.sessions) == 1, what="the session")
            (session,) = lab_server.sessions.values()
            wait_until(lambda: session.stats.reports >= 1, 60, "the first report")
            pool = lab_server.executor
            (old_pid,) = pool.pids  # type: ignore[attr-defined]
            os.kill(old_pid, signal.SIGKILL)
            wait_until(lambda: pool.restarts == 1, 30, "a new render process")  # type: ignore[attr-defined]
            reports = session.stats.reports
            tab.send_gui_value(tab.gui_uuid("Kd"), 2.0)
            wait_until(lambda: session.stats.reports > reports, 60, "a report after the kill")
            assert session.tab.report.last is not None
            assert session.tab.report.last.run.params.kd == 2.0
            assert old_pid not in pool.pids  # type: ignore[attr-defined]
    finally:
        lab_server.stop()


def test_a_lesson_pick_that_arrives_after_its_tab_left_builds_nothing() -> None:
    lab_server = LabServer(LESSONS, "pid_terms", port=0, render_processes=0)
    try:
        tab = ProtocolClient(lab_server.url)
        wait_until(lambda: len(lab_server.sessions) == 1, what="the session")
        (client,) = lab_server.viser.get_clients().values()
        tab.close()
        wait_until(lambda: not lab_server.sessions, what="the session to close")
        # What the picker's callback does when viser runs it late, after the disconnect.
        lab_server._switch(client)
        assert not lab_server.sessions, "a session for a tab that is gone"
        wait_until(lambda: not _threads_named("sim-"), 20, "no simulation thread left")
    finally:
        lab_server.stop()


def test_each_tab_shows_how_fast_its_arm_runs_against_real_time(two_tabs) -> None:
    first, first_session, _, _ = two_tabs
    wait_until(
        lambda: "× real time" in first_session.tab.controls.status.content,
        what="the real-time factor in the status line",
    )
    factor = first_session.stats.real_time_factor
    assert 0.0 < factor < 1.5, f"the arm runs at {factor:.2f}× real time"
    first.wait_for(
        lambda m: (
            m.get("type") == "GuiUpdateMessage"
            and "× real time" in str(m.get("updates", {}).get("_markdown", ""))
        )
    )
