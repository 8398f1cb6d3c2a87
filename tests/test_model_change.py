"""A setting that picks another model (``Lesson.model_for``: the MPC lesson's ``plant``) rebuilds
the live tab on it, the other values kept; headless runs, reports and sweeps use it too."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any

import pytest
from helpers import open_tab, wait_until

from lab.lesson import run_lesson, sweep
from lab.server.app import LabServer
from lab.server.report import render_report
from lessons import LESSONS
from lessons.mpc import LESSON as MPC
from lessons.mpc import Params


@pytest.fixture(scope="module")
def lab() -> Iterator[LabServer]:
    server = LabServer({"mpc": MPC}, "mpc", port=0, render_processes=0)
    yield server
    server.stop()


def newest_uuid(client: Any, label_prefix: str) -> str:
    """The uuid of the newest GUI element whose label starts with ``label_prefix``."""
    for message in reversed(client.messages()):
        label = str((message.get("props") or {}).get("label") or "")
        if label.startswith(label_prefix):
            return str(message["uuid"])
    raise AssertionError(f"no {label_prefix!r} widget")


def test_choosing_the_arm_rebuilds_the_tab_on_its_model_with_the_other_values(lab) -> None:
    client, session = open_tab(lab)
    try:
        assert session.simulation.model.nu == 1 and session.model_file == "joint.xml"
        client.send_gui_value(client.gui_uuid("horizon N"), 12.0)
        wait_until(lambda: session.params.horizon_steps == 12.0, what="N = 12")
        client.send_gui_value(client.gui_uuid("plant"), "arm2")

        def rebuilt() -> Any:
            sessions = list(lab.sessions.values())
            return sessions[0] if sessions and sessions[0] is not session else None

        wait_until(lambda: rebuilt() is not None, what="a new session on the arm")
        new = rebuilt()
        assert new.model_file == "arm2.xml" and new.simulation.model.nu == 2
        assert new.params.plant == "arm2" and new.params.horizon_steps == 12.0
        wait_until(lambda: not session._thread.is_alive(), what="the old session to stop")
        wait_until(lambda: new.stats.frames > 3, what="the arm to run")
        client.send_gui_value(newest_uuid(client, "horizon N"), 20.0)  # the new tab's slider
        wait_until(lambda: new.params.horizon_steps == 20.0, what="N = 20 on the arm")
        assert list(lab.sessions.values()) == [new], "a value that keeps the model: no rebuild"
    finally:
        client.close()


def test_headless_runs_reports_and_sweeps_use_the_chosen_arms_model() -> None:
    arm2 = dataclasses.replace(Params(), plant="arm2", horizon_sweep=False)
    assert MPC.model_file_for(arm2) == "arm2.xml" and MPC.model_file_for(Params()) == "joint.xml"
    assert run_lesson(MPC, arm2, duration_s=0.2).result.trace.q.shape[1] == 2
    run, image = render_report(MPC, arm2)
    assert run.result.trace.q.shape[1] == 2 and image.size > 0
    swept = sweep(MPC, arm2, "horizon_steps", [5.0, 10.0], duration_s=0.2)
    assert all(r.result.trace.q.shape[1] == 2 for r in swept.runs)


def test_a_lesson_without_model_for_always_uses_its_model_file() -> None:
    lesson = LESSONS["pid_terms"]
    assert lesson.model_file_for(lesson.default_params()) == lesson.model_file
