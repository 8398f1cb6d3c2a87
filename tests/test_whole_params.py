"""A count (MPC's horizon N) sent between whole numbers — a benchmark's or a student's 40.6 —
is rounded where browser values are made safe, so the live arm runs on instead of failing
inside its simulation (which restarted the lesson)."""

from __future__ import annotations

from helpers import wait_until

from lab.parameters import coerce_value, param_specs
from lab.server.app import LabServer
from lab.server.protocol_client import ProtocolClient
from lessons import LESSONS


def test_a_whole_slider_rounds_and_clamps_and_a_float_slider_keeps_what_was_typed() -> None:
    specs = {spec.name: spec for spec in param_specs(LESSONS["mpc"].params_type)}
    horizon = specs["horizon_steps"]
    assert horizon.whole
    assert coerce_value(horizon, 40.6) == 41.0
    assert coerce_value(horizon, 0.2) == horizon.low
    assert coerce_value(horizon, 1e9) == horizon.high
    kp = {s.name: s for s in param_specs(LESSONS["pid_terms"].params_type)}["kp"]
    assert not kp.whole and coerce_value(kp, 20.3) == 20.3


def test_a_link_with_a_fractional_count_uses_the_whole_number_and_says_so() -> None:
    from lab.links import read_link

    link = read_link("lesson=mpc&horizon_steps=40.6", LESSONS, "pid_terms")
    assert link.params(LESSONS).horizon_steps == 41.0
    assert link.notes == ("horizon_steps = `40.6` is a count; 41 steps is used.",)


def test_the_mpc_lesson_takes_a_fractional_horizon_from_a_browser_and_runs_on() -> None:
    server = LabServer(LESSONS, "mpc", port=0, render_processes=0)
    try:
        with ProtocolClient(server.url) as tab:
            wait_until(lambda: len(server.sessions) == 1, what="the session")
            (session,) = server.sessions.values()
            horizon = tab.gui_uuid("horizon N")
            tab.send_gui_value(horizon, 40.6)
            wait_until(lambda: session.params.horizon_steps == 41.0, what="N = 41")
            tab.wait_for(  # the box shows 41 once the student pauses, and says why
                lambda m: (
                    m.get("uuid") == horizon
                    and "a whole number" in str((m.get("updates") or {}).get("label", ""))
                )
            )
            wait_until(
                lambda: (
                    session.tab.report.last is not None
                    and session.tab.report.last.run.params.horizon_steps == 41.0
                ),
                30,
                "the report of N = 41",
            )
            steps = session.stats.control_steps
            wait_until(lambda: session.stats.control_steps > steps + 100, what="the arm running")
            assert server.sessions == {next(iter(server.sessions)): session}, "not restarted"
            assert not session.failed
    finally:
        server.stop()
