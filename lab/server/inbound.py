"""What a browser tab may send: each incoming websocket frame checked before viser reads it.

viser decodes every frame and converts a widget's new value to the widget's type before any
callback of the lab runs: a slider takes ``"150.0"`` as 150 and ``True`` as 1.0, a checkbox
takes Python truthiness (``"false"`` is on). A frame it cannot decode (bad msgpack, an unknown
message type, a transform control at ``"abc"``) raises inside its reader and drops the tab with
close code 1011 and a traceback. These checks run first, on the raw msgpack values, so that
only values of the declared type reach viser; anything else is ignored with one short reason.

Pure functions of the frame and of a widget lookup (see :mod:`lab.server.guards`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import msgspec
import viser._messages as messages

#: The longest text a tab may send as a widget value [characters].
MAX_TEXT_CHARS = 10_000
#: Values in log lines are cut to this many characters.
SHOWN_CHARS = 80
#: Numeric fields of the tab → server messages the lab checks: field → length (0: a scalar).
_NUMERIC_FIELDS: dict[str, dict[str, int]] = {
    "TransformControlsUpdateMessage": {"wxyz": 4, "position": 3},
    "ViewerCameraMessage": {
        "wxyz": 4,
        "position": 3,
        "look_at": 3,
        "up_direction": 3,
        "fov": 0,
        "near": 0,
        "far": 0,
        "image_height": 0,
        "image_width": 0,
    },
}


@dataclass(frozen=True)
class Widget:
    """What the checks need to know of a widget a tab may change.

    Attributes:
        label: For log lines.
        value: Its current value (its type is the type a new value must have).
        options: A dropdown's or button group's choices, else None.
        is_button: A button (sends ``True`` when clicked) or a button group.
    """

    label: str
    value: Any
    options: tuple[str, ...] | None = None
    is_button: bool = False


def shown(value: Any, limit: int = SHOWN_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters, for one log line."""
    if isinstance(value, str) and len(value) > 4 * limit:
        value = value[: 4 * limit]  # never repr a 5 MB string just to cut it
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 1]}…"


def frame_refusal(frame: bytes | str, widget_of: Callable[[str], Widget | None]) -> str | None:
    """Why viser must not see ``frame``, or None if it may.

    Args:
        frame: One websocket frame from a tab.
        widget_of: The widget a uuid names in this tab (None: unknown; viser ignores those).
    """
    if not isinstance(frame, bytes):
        return "a text frame (the viser protocol is binary)"
    try:
        mapping = msgspec.msgpack.decode(frame)
    except msgspec.DecodeError:
        return f"not msgpack ({len(frame)} bytes)"
    if not isinstance(mapping, dict) or not isinstance(mapping.get("type"), str):
        return f"not a message: {shown(mapping)}"
    type_name = mapping["type"]
    reason = _field_refusal(type_name, mapping, widget_of)
    if reason is not None:
        return f"{shown(type_name, 40)}: {reason}"
    try:
        messages.Message.deserialize(frame)
    except Exception as error:  # whatever viser's decoder would raise in its reader
        return f"{shown(type_name, 40)} does not decode ({type(error).__name__})"
    return None


def _field_refusal(
    type_name: str, mapping: dict[Any, Any], widget_of: Callable[[str], Widget | None]
) -> str | None:
    if type_name == "GuiUpdateMessage":
        return gui_update_refusal(mapping.get("uuid"), mapping.get("updates"), widget_of)
    for field, length in _NUMERIC_FIELDS.get(type_name, {}).items():
        if field not in mapping:
            continue  # viser reports a missing field itself (does not decode)
        reason = _numbers_refusal(mapping[field], length)
        if reason is not None:
            return f"{field} {reason}"
    return None


def gui_update_refusal(
    uuid: Any, updates: Any, widget_of: Callable[[str], Widget | None]
) -> str | None:
    """Why a widget update must be refused: only ``value``, of the widget's own type."""
    if not isinstance(uuid, str) or not isinstance(updates, dict):
        return "malformed (expected a uuid and a dict of updates)"
    widget = widget_of(uuid)
    if widget is None:
        return None  # not this tab's widget: viser ignores it
    if set(updates) != {"value"}:
        names = ", ".join(shown(name, 20) for name in list(updates)[:5])
        return f"{widget.label!r}: only its value may be set, not {names or 'nothing'}"
    reason = value_refusal(widget, updates["value"])
    return None if reason is None else f"{widget.label!r}: {reason}"


def value_refusal(widget: Widget, value: Any) -> str | None:
    """Why ``value`` cannot be ``widget``'s new value, or None."""
    current = widget.value
    if widget.options is not None:
        if isinstance(value, str) and value in widget.options:
            return None
        return f"{shown(value)} is not one of its options"
    if widget.is_button:
        return None if value is True else f"{shown(value)} is not a click (true)"
    if isinstance(current, tuple):
        return _tuple_refusal(current, value)
    return _scalar_refusal(current, value)


def _scalar_refusal(current: Any, value: Any) -> str | None:
    if isinstance(current, bool):
        return None if isinstance(value, bool) else f"{shown(value)} is not true or false"
    if isinstance(current, (int, float)):
        return _number_refusal(value)
    if isinstance(current, str):
        if not isinstance(value, str):
            return f"{shown(value)} is not text"
        if len(value) > MAX_TEXT_CHARS:
            return f"{len(value)} characters of text (at most {MAX_TEXT_CHARS})"
        return None
    return None  # a widget kind the lab does not use: viser's own handling


def _tuple_refusal(current: tuple[Any, ...], value: Any) -> str | None:
    if not isinstance(value, (list, tuple)) or len(value) != len(current):
        return f"{shown(value)} is not a list of {len(current)} values"
    for old, new in zip(current, value, strict=True):
        reason = _scalar_refusal(old, new)
        if reason is not None:
            return reason
    return None


def _number_refusal(value: Any) -> str | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"{shown(value)} is not a number"
    if not math.isfinite(value):
        return f"{shown(value)} is not a finite number"
    return None


def _numbers_refusal(value: Any, length: int) -> str | None:
    """A finite number (``length`` 0) or a list of ``length`` finite numbers."""
    if length == 0:
        return _number_refusal(value)
    if not isinstance(value, (list, tuple)) or len(value) != length:
        return f"{shown(value)} is not a list of {length} numbers"
    for item in value:
        reason = _number_refusal(item)
        if reason is not None:
            return reason
    return None
