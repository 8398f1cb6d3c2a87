"""Which frames from a tab reach viser: only values of a widget's declared type, only frames that
decode (the checks themselves; over a real socket in test_guards.py)."""

from __future__ import annotations

import math

import msgspec
import pytest
import viser._messages as messages

from lab.server.inbound import Widget, frame_refusal, shown, value_refusal
from lab.server.protocol_client import first_camera_message

SLIDER = Widget("Kp [N·m/rad]", 20.0)
COUNT = Widget("points", 6)
CHECKBOX = Widget("gravity compensation", False)
DROPDOWN = Widget("Lesson", "PID terms", options=("PID terms", "LQR"))
BUTTON = Widget("Run sweep", False, is_button=True)
BUTTONS = Widget("Run", "Reset", options=("Reset", "Push"), is_button=True)
VECTOR = Widget("offset", (0.0, 0.0, 0.0))
WIDGETS = {"slider": SLIDER, "checkbox": CHECKBOX, "dropdown": DROPDOWN}


def encode(message: messages.Message) -> bytes:
    return msgspec.msgpack.encode(message.as_serializable_dict())


def raw(mapping: dict) -> bytes:
    return msgspec.msgpack.encode(mapping)


@pytest.mark.parametrize(
    ("widget", "value"),
    [
        (SLIDER, 35.0),
        (SLIDER, 35),  # JavaScript has one number type
        (SLIDER, 1e9),  # out of range: the widget clamps it, the type is right
        (COUNT, 7.0),
        (CHECKBOX, True),
        (DROPDOWN, "LQR"),
        (BUTTON, True),
        (BUTTONS, "Push"),
        (VECTOR, [0.1, 0.2, 0.3]),
    ],
)
def test_a_value_of_the_widgets_type_is_accepted(widget: Widget, value: object) -> None:
    assert value_refusal(widget, value) is None


@pytest.mark.parametrize(
    ("widget", "value"),
    [
        (SLIDER, "150.0"),  # viser would take it as 150
        (SLIDER, True),  # viser would take it as 1.0
        (SLIDER, None),
        (SLIDER, math.nan),
        (SLIDER, math.inf),
        (SLIDER, [1.0]),
        (CHECKBOX, "false"),  # viser would take it as on
        (CHECKBOX, 1),
        (DROPDOWN, "Something else"),
        (DROPDOWN, 3),
        (BUTTON, False),
        (BUTTON, "x"),
        (BUTTONS, "Explode"),
        (VECTOR, [0.1, 0.2]),
        (VECTOR, [0.1, "a", 0.3]),
        (Widget("name", ""), "x" * 20_000),
    ],
)
def test_a_value_of_another_type_is_refused(widget: Widget, value: object) -> None:
    assert value_refusal(widget, value) is not None, f"{value!r} for {widget.label}"


def test_a_refusal_names_the_widget_and_shows_the_value_cut_short() -> None:
    frame = raw(
        {"type": "GuiUpdateMessage", "uuid": "slider", "updates": {"value": "x" * 5_000_000}}
    )
    refusal = frame_refusal(frame, WIDGETS.get)
    assert refusal is not None
    assert "Kp [N·m/rad]" in refusal and "is not a number" in refusal
    assert len(refusal) < 200, f"one short line, not the 5 MB value: {len(refusal)} characters"


def test_only_a_widgets_value_may_be_set_not_its_range_or_options() -> None:
    for updates in ({"min": -1e9}, {"value": 3.0, "max": 1e9}, {"options": ["x"]}, {}):
        frame = raw({"type": "GuiUpdateMessage", "uuid": "slider", "updates": updates})
        assert frame_refusal(frame, WIDGETS.get) is not None, f"updates {updates}"


def test_an_update_for_a_widget_the_tab_does_not_have_is_left_to_viser() -> None:
    frame = encode(messages.GuiUpdateMessage("unknown-uuid", {"value": "anything"}))
    assert frame_refusal(frame, WIDGETS.get) is None


@pytest.mark.parametrize(
    "frame",
    [
        b"\xc1\xff\x00",  # not msgpack
        raw({"type": "NoSuchMessage"}),
        raw([1, 2, 3]),
        raw({"no": "type"}),
        raw({"type": "GuiUpdateMessage", "uuid": "slider", "updates": [1]}),
        raw({"type": "GuiUpdateMessage"}),
        "a text frame",
    ],
)
def test_a_frame_that_does_not_decode_to_a_message_is_refused(frame: bytes | str) -> None:
    assert frame_refusal(frame, WIDGETS.get) is not None


@pytest.mark.parametrize(
    "position", ["abc", None, [0.0, 0.0], [0.0, math.nan, 0.0], [True, 0.0, 0.0], ["1", 0, 0]]
)
def test_a_transform_control_update_needs_three_finite_numbers(position: object) -> None:
    frame = raw(
        {
            "type": "TransformControlsUpdateMessage",
            "name": "/hand",
            "wxyz": [1.0, 0.0, 0.0, 0.0],
            "position": position,
            "owner": "",
        }
    )
    assert frame_refusal(frame, WIDGETS.get) is not None, f"position {position!r}"


def test_a_well_formed_transform_control_update_and_camera_pass() -> None:
    drag = messages.TransformControlsUpdateMessage("/hand", (1.0, 0.0, 0.0, 0.0), (0.1, 0.0, 0.5))
    assert frame_refusal(encode(drag), WIDGETS.get) is None
    assert frame_refusal(encode(first_camera_message()), WIDGETS.get) is None


def test_shown_cuts_a_long_value_to_one_short_line() -> None:
    assert shown("x" * 5_000_000).endswith("…") and len(shown("x" * 5_000_000)) == 80
    assert shown(3.5) == "3.5"
