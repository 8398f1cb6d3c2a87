"""The task-space controls of a tab: the x_d gizmo, the hand that pushes the tip, the Cartesian
push button and the force arrows — driven over viser's protocol, checked on the server."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import task_space_probe
from helpers import open_tab, wait_until

from lab.errors import LabError
from lab.pushes import SitePush
from lab.server.app import LabServer
from lab.server.protocol_client import ProtocolClient
from lab.server.session import LessonSession
from lab.server.task_space import (
    ARROW_MAX_LENGTH_M,
    HAND_FORCE_LIMIT_N,
    HAND_STIFFNESS_N_M,
    arrow_vector_m,
    hand_force_n,
)
from lab.sim import SiteForce

LESSONS = {"task_space_probe": task_space_probe.LESSON}


@pytest.fixture(scope="module")
def probe_server() -> Iterator[LabServer]:
    server = LabServer(LESSONS, "task_space_probe", port=0, render_processes=0)
    yield server
    server.stop()


@pytest.fixture
def tab(probe_server: LabServer) -> Iterator[tuple[ProtocolClient, LessonSession]]:
    client, session = open_tab(probe_server)
    wait_until(lambda: session.stats.frames > 3, what="frames")
    yield client, session
    client.close()
    wait_until(
        lambda: session.client.client_id not in probe_server.sessions, what="the session to close"
    )


def _x_d(session: LessonSession) -> np.ndarray:
    controller = session.simulation.controller
    return np.asarray(controller.x_d_m)  # type: ignore[attr-defined]


def test_dragging_the_target_gizmo_moves_x_d_on_the_simulation(tab) -> None:
    client, session = tab
    client.wait_for(lambda m: m.get("name") == "/target_xd")
    client.drag_gizmo("/target_xd", [(0.55, 0.0, 0.75), (0.6, 0.0, 0.8)])
    wait_until(lambda: np.allclose(_x_d(session), (0.6, 0.0, 0.8)), what="x_d to follow")


@pytest.mark.parametrize(
    ("sent", "expected"),
    [((5.0, 3.0, -9.0), (0.8, 0.0, 0.4)), ((0.1, -1.0, 2.0), (0.2, 0.0, 1.1))],
)
def test_a_target_outside_the_box_is_clamped_into_it(tab, sent, expected) -> None:
    client, session = tab
    client.wait_for(lambda m: m.get("name") == "/target_xd")
    client.move_gizmo("/target_xd", sent)
    wait_until(lambda: np.allclose(_x_d(session), expected), what=f"x_d clamped to {expected}")


def test_a_non_finite_target_is_refused_and_x_d_kept(tab) -> None:
    client, session = tab
    client.wait_for(lambda m: m.get("name") == "/target_xd")
    client.move_gizmo("/target_xd", (0.5, 0.0, 0.9))
    wait_until(lambda: np.allclose(_x_d(session), (0.5, 0.0, 0.9)), what="a good x_d")
    client.move_gizmo("/target_xd", (math.nan, 0.0, 0.9))
    client.move_gizmo("/target_xd", (math.inf, 0.0, 0.9))
    frames = session.stats.frames
    wait_until(lambda: session.stats.frames > frames + 5, what="frames after the bad values")
    np.testing.assert_allclose(_x_d(session), (0.5, 0.0, 0.9))
    assert session.simulation.time_s > 0 and np.all(np.isfinite(session.simulation.q_rad))


def test_dragging_the_hand_pushes_the_tip_with_a_spring_force_that_stops_on_release(tab) -> None:
    client, session = tab
    client.wait_for(lambda m: m.get("name") == "/hand")
    simulation = session.simulation
    client.start_drag("/hand")
    tip = simulation.data.site_xpos[simulation.model.site("ee").id].copy()
    for k in range(1, 6):  # a drag is a stream of updates (~20 Hz in a browser)
        hand = (float(tip[0]) + 0.02 * k, 0.0, float(tip[2]))
        client.move_gizmo("/hand", hand)
        time.sleep(0.05)

    def hand_forces() -> list[SiteForce]:
        return [
            d
            for d in simulation.live_disturbances
            if isinstance(d, SiteForce) and d.duration_s == math.inf
        ]

    wait_until(lambda: len(hand_forces()) == 1, what="the hand's force")
    force = np.array(hand_forces()[0].force_n)
    # The tip moves under the pull (and its height with it), so only the pull's sense along x and
    # its plane are fixed; the z part depends on how far the arm has yielded when it is read.
    assert force[0] > 0 and force[1] == 0.0, f"pulling along +x in the x–z plane, got {force} N"
    assert np.linalg.norm(force) <= HAND_STIFFNESS_N_M * 0.1 + 1e-9, "at most K·(hand − tip)"
    wait_until(
        lambda: any(m.get("name") == "/push_arrow" for m in client.messages()),
        what="the push arrow",
    )
    client.end_drag("/hand")
    wait_until(lambda: not hand_forces(), what="the hand's force to stop on release")
    np.testing.assert_array_equal(session.task_space.hand_force_n, 0.0)


def test_the_hand_force_is_capped_however_far_the_hand_is_dragged() -> None:
    force = hand_force_n(np.array([100.0, 0.0, 0.0]), np.zeros(3))
    assert np.linalg.norm(force) == pytest.approx(HAND_FORCE_LIMIT_N)
    np.testing.assert_allclose(
        hand_force_n(np.array([0.0, 0.0, 0.1]), np.zeros(3)), (0.0, 0.0, HAND_STIFFNESS_N_M * 0.1)
    )


def test_the_push_button_applies_a_site_force_along_the_chosen_direction(tab) -> None:
    client, session = tab
    force = client.gui_uuid("push force")
    direction = client.gui_uuid("push direction")
    client.send_gui_value(force, 1e6)  # clamped to the slider's range
    client.send_gui_value(direction, "−z (down)")
    wait_until(lambda: session.tab.push.params.direction == "−z (down)", what="the direction")
    client.send_gui_value(direction, "sideways")  # refused: the direction stays
    wait_until(lambda: session.tab.push.params.force_n == 100.0, what="the force to be clamped")
    client.click_button(client.gui_uuid("Run"), "Push")

    def pushes() -> list[SiteForce]:
        return [
            d
            for d in session.simulation.live_disturbances
            if isinstance(d, SiteForce) and d.duration_s < math.inf
        ]

    wait_until(lambda: len(pushes()) >= 1, what="the push")
    np.testing.assert_allclose(pushes()[-1].force_n, (0.0, 0.0, -100.0))
    assert session.tab.push.params.direction == "−z (down)", "the refused direction changed nothing"


def test_pushes_in_a_burst_replace_each_other_instead_of_adding_up(tab) -> None:
    client, session = tab
    for _ in range(10):
        session.command("Push")
    frames = session.stats.frames
    wait_until(lambda: session.stats.frames > frames + 3, what="frames after the pushes")
    acting = [d for d in session.simulation.live_disturbances if isinstance(d, SiteForce)]
    assert len(acting) == 1, f"one push acts at a time, got {len(acting)}"


def test_a_lesson_that_rebuilds_its_config_keeps_the_tabs_live_push(tab) -> None:
    client, session = tab
    session.command("Push")
    wait_until(
        lambda: any(isinstance(d, SiteForce) for d in session.simulation.live_disturbances),
        what="the push",
    )
    client.send_gui_value(client.gui_uuid("Kp"), 80.0)  # the probe's apply_params drops all
    wait_until(lambda: session.params.kp == 80.0, what="Kp")
    frames = session.stats.frames
    wait_until(lambda: session.stats.frames > frames + 3, what="frames after the change")
    assert any(isinstance(d, SiteForce) for d in session.simulation.live_disturbances)
    assert not any(isinstance(d, SiteForce) for d in session.simulation.config.disturbances), (
        "the lesson's own disturbances never see the browser's push"
    )


def test_the_force_arrows_are_drawn_with_their_size_in_newtons(tab) -> None:
    client, session = tab
    session.command("Push")
    message = client.wait_for(
        lambda m: (
            m.get("type") == "LabelMessage"
            and m.get("name") == "/forces/readout"
            and " N" in str((m.get("props") or {}).get("text", ""))
        ),
    )
    assert "measured" in message["props"]["text"]


def test_arrows_are_scaled_per_newton_and_capped() -> None:
    np.testing.assert_allclose(arrow_vector_m(np.array([10.0, 0.0, 0.0])), (0.1, 0.0, 0.0))
    assert np.linalg.norm(arrow_vector_m(np.array([0.0, 0.0, 1e4]))) == pytest.approx(
        ARROW_MAX_LENGTH_M
    )


def test_an_unknown_push_direction_is_a_clear_error() -> None:
    push = SitePush(site="ee")
    params = dataclasses.replace(push.params_type(), direction="up")
    with pytest.raises(LabError, match="unknown push direction 'up'"):
        push.disturbance(params, 0.0)


def chart_update(client: ProtocolClient, prop: str) -> Any:
    """The value of the first update of ``prop`` sent to the tab's (kept) scope chart."""
    message = client.wait_for(lambda m: prop in (m.get("updates") or {}))
    return message["updates"][prop]


def test_a_lesson_declares_what_its_live_scope_plots(tab) -> None:
    client, session = tab
    labels = [series["label"] for series in chart_update(client, "series")]
    assert labels == ["t − now [s]", "x [m]", "z [m]", "|F| [N]"]
    axes = [axis.get("label") for axis in chart_update(client, "axes")]
    assert axes == ["time before now [s]", "tip position [m]", "force [N]"]
    wait_until(lambda: len(session.tab.scope.samples) > 10, what="scope samples")
    sample = session.tab.scope.samples[-1]
    assert len(sample) == 4 and 0.0 < sample[1] < 1.0, f"t, x, z, |F|: {sample}"


def test_moving_the_wall_with_its_slider_redraws_it_where_the_physics_has_it() -> None:
    from lessons import LESSONS as ALL

    server = LabServer(
        {"impedance_admittance": ALL["impedance_admittance"]},
        "impedance_admittance",
        port=0,
        render_processes=0,
    )
    try:
        with ProtocolClient(server.url) as client:
            wait_until(lambda: len(server.sessions) == 1, what="the session")
            (session,) = server.sessions.values()

            def wall_meshes_at(x_m: float) -> bool:
                return any(
                    m.get("type") == "SetPositionMessage"
                    and str(m.get("name", "")).startswith("/fixed_bodies/wall/")
                    and abs(float(m["position"][0]) - x_m) < 1e-6
                    for m in client.messages()
                )

            simulation = session.simulation
            wall = simulation.model.body("wall").id
            wait_until(
                lambda: wall_meshes_at(float(simulation.model.body_pos[wall, 0])),
                what="the wall drawn where the lesson put it, not where the MJCF has it",
            )
            client.send_gui_value(client.gui_uuid("wall position"), 0.75)
            wait_until(lambda: session.params.surface_x_m == 0.75, what="the new wall position")
            wait_until(
                lambda: float(simulation.model.body_pos[wall, 0]) > 0.75,
                what="the physics' wall to move",
            )
            moved = float(simulation.model.body_pos[wall, 0])
            wait_until(lambda: wall_meshes_at(moved), what="the wall redrawn at its new place")
    finally:
        server.stop()


def test_a_lesson_without_a_new_step_shows_no_new_step_button(tab) -> None:
    client, _ = tab
    message = client.wait_for(lambda m: (m.get("props") or {}).get("label") == "Run")
    assert tuple(message["props"]["options"]) == ("Reset", "Push")


def test_the_target_gizmo_follows_a_target_the_lesson_moves_itself(tab) -> None:
    client, session = tab
    client.wait_for(lambda m: m.get("name") == "/target_xd")
    moved = np.array([0.62, 0.0, 0.85])
    start = len(client.received)
    session.simulation.controller.x_d_m = moved.copy()  # as a slider or a scenario would

    def placed_at(message: dict) -> bool:
        position = message.get("position")
        return (
            message.get("type") == "SetPositionMessage"
            and message.get("name") == "/target_xd"
            and position is not None
            and np.allclose(position, moved, atol=1e-6)
        )

    client.wait_for(placed_at, start=start, timeout_s=10)
