"""A lesson's live actions: buttons beside Reset and Push that change parameters now (the
computed-torque lesson's "Pick up 1 kg" / "Drop it"), driven over viser's protocol and checked
on the server and on MuJoCo's model of the plant."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any

import pytest
from helpers import open_tab, wait_until

from lab.errors import LabError
from lab.lesson import LiveAction
from lab.server.app import LabServer
from lessons import LESSONS
from lessons.computed_torque import ARM2_LESSON, Params
from lessons.computed_torque.arms import arm_model


@pytest.fixture(scope="module")
def tab() -> Iterator[tuple[Any, Any]]:
    server = LabServer({"computed_torque": LESSONS["computed_torque"]}, "computed_torque", port=0)
    client, session = open_tab(server)
    try:
        wait_until(lambda: session.stats.frames > 3, what="frames")
        yield client, session
    finally:
        client.close()
        server.stop()


def _plant_mass_kg(session: Any) -> float:
    return float(session.simulation.model.body_mass.sum())


def test_picking_up_the_payload_puts_its_mass_on_the_plant_and_the_slider_shows_it(tab) -> None:
    client, session = tab
    empty_kg = float(arm_model("arm2.xml").body_mass.sum())
    now = client.gui_uuid("Now")
    wait_until(lambda: abs(_plant_mass_kg(session) - empty_kg) < 1e-9, what="the empty plant")
    client.click_button(now, "Pick up 1 kg")
    wait_until(lambda: session.params.payload_kg == 1.0, what="payload_kg = 1 kg")
    wait_until(
        lambda: abs(_plant_mass_kg(session) - (empty_kg + 1.0)) < 1e-9,
        what="1 kg more on MuJoCo's plant",
    )
    slider = client.gui_uuid("payload")
    wait_until(
        lambda: any(
            m.get("uuid") == slider and (m.get("updates") or {}).get("value") == 1.0
            for m in client.messages()
        ),
        what="the payload slider to show 1 kg",
    )
    client.click_button(now, "Drop it")
    wait_until(lambda: session.params.payload_kg == 0.0, what="payload_kg = 0")
    wait_until(lambda: abs(_plant_mass_kg(session) - empty_kg) < 1e-9, what="the mass gone")


def test_an_unknown_action_label_from_a_browser_changes_nothing(tab) -> None:
    client, session = tab
    before = session.params
    client.click_button(client.gui_uuid("Now"), "Pick up 1000 kg")
    frames = session.stats.frames
    wait_until(lambda: session.stats.frames > frames + 5, what="frames after the bad label")
    assert session.params == before


def test_an_action_may_not_take_a_label_the_tab_has_already() -> None:
    clash = LiveAction("Push", lambda params: {})
    with pytest.raises(LabError, match="the live action 'Push' would share its button's label"):
        dataclasses.replace(ARM2_LESSON, live_actions=(clash,))
    twice = LiveAction("Drop it", lambda params: {})
    with pytest.raises(LabError, match="'Drop it'"):
        dataclasses.replace(ARM2_LESSON, live_actions=(*ARM2_LESSON.live_actions, twice))


def test_the_payload_actions_set_the_payload_each_arm_is_challenged_with() -> None:
    for lesson in (ARM2_LESSON, LESSONS["computed_torque_arm7"]):
        *pick_ups, drop = lesson.live_actions
        # Both arms' buttons on either (the tab switches arm): arm2's 1 kg, arm7's 3 kg.
        for pick_up, kg in zip(pick_ups, (1.0, 3.0), strict=True):
            assert pick_up.label == f"Pick up {kg:g} kg"
            assert pick_up.changes(Params()) == {"payload_kg": kg}
        assert drop.label == "Drop it"
        assert drop.changes(dataclasses.replace(Params(), payload_kg=3.0)) == {"payload_kg": 0.0}


def test_adaptive_arms_buttons_pick_the_payload_up_now_and_drop_it() -> None:
    from lessons.adaptive_arm import LESSON as ADAPTIVE_ARM
    from lessons.adaptive_arm.plant import PickUpSimulation

    pick_up, drop = ADAPTIVE_ARM.live_actions
    late = dataclasses.replace(ADAPTIVE_ARM.default_params(), pick_up_at_s=30.0, payload_held=False)
    simulation = ADAPTIVE_ARM.build_simulation(ADAPTIVE_ARM.load_model(), late)
    assert isinstance(simulation, PickUpSimulation)
    simulation.run(0.2)
    assert not simulation.carrying, "nothing held before the button"
    picked = dataclasses.replace(late, **pick_up.changes(late))
    ADAPTIVE_ARM.apply_params(simulation, picked)
    simulation.step()  # (the plant changes at the next control period)
    assert simulation.carrying, "held at once, though the run's pick-up time was 30 s"
    dropped = dataclasses.replace(picked, **drop.changes(picked))
    ADAPTIVE_ARM.apply_params(simulation, dropped)
    simulation.step()
    assert not simulation.carrying
