"""Lesson parameters → browser controls, with every incoming value checked on the server.

viser does not enforce a slider's min/max: a browser (or a script speaking viser's protocol)
can send NaN, ±inf, 1e9 or the wrong type, and the browser itself sends every keystroke's partial
value while a user types into the number box. Every value therefore goes through
:func:`lab.parameters.coerce_value`: numbers are clamped into range, anything unusable is refused
and the widget is put back to the last good value.

A clamped value is used at once but written back to the widget only once the user has stopped
typing (:data:`TYPING_PAUSE_S` without a new value for it): writing "50" into the box after the
"1" of "1500" would turn the 1500 the user meant into 3000. The widget's label then says the
value was kept within its range, for a few seconds.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
from collections.abc import Callable, Iterator
from typing import Any

import viser

from lab.parameters import ParamSpec, coerce_value

LOGGER = logging.getLogger("lab.server")

ParamChange = Callable[[str, Any], None]

#: A clamped value is written back after this long without a new value for its widget [s].
TYPING_PAUSE_S = 1.5
#: How long a widget's label says its value was kept within range [s].
NOTE_S = 5.0
#: A refused value is logged with at most this many characters of it.
LOG_VALUE_CHARS = 80


class ParamControls:
    """The widgets of one lesson's parameters in one tab.

    Args:
        gui: The tab's GUI API (``client.gui``).
        specs: The lesson's parameter specs.
        values: Initial values, name → value.
        on_change: Called with (name, safe value) after a valid change.
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        specs: tuple[ParamSpec, ...],
        values: dict[str, Any],
        on_change: ParamChange,
    ) -> None:
        self._specs = {spec.name: spec for spec in specs}
        self._values = dict(values)
        self._on_change = on_change
        self._lock = threading.RLock()  # setting a handle's value may re-enter receive()
        self._timers: dict[str, threading.Timer] = {}
        self._raw: dict[str, object] = {}  # what arrived last per name (before it was made safe)
        self._closed = False
        self.handles: dict[str, Any] = {}
        for spec in specs:
            handle = self._add_widget(gui, spec, values[spec.name])
            handle.on_update(self._make_callback(spec))
            self.handles[spec.name] = handle

    @staticmethod
    def _add_widget(gui: viser.GuiApi, spec: ParamSpec, value: Any) -> Any:
        if spec.kind == "bool":
            return gui.add_checkbox(spec.label, initial_value=bool(value), hint=spec.help)
        if spec.kind == "choice":
            return gui.add_dropdown(
                spec.label, options=spec.options, initial_value=value, hint=spec.help
            )
        return gui.add_slider(
            spec.display_label,
            min=spec.low,
            max=spec.high,
            step=spec.step,
            initial_value=float(value),
            hint=f"{spec.help} ({spec.range_text})",
        )

    def _make_callback(self, spec: ParamSpec) -> Callable[[Any], None]:
        def callback(event: Any) -> None:
            self.receive(spec.name, event.target.value)

        return callback

    def receive(self, name: str, raw: object) -> Any | None:
        """Validate a value that arrived for ``name``; returns the value used, or None if refused.

        Thread-safe: viser runs callbacks on a pool, concurrently and out of order; each reads
        the handle's newest value, so the last one to run applies what arrived last.
        """
        spec = self._specs.get(name)
        if spec is None:
            return None
        safe = coerce_value(spec, raw)
        handle = self.handles[name]
        if safe is None:
            LOGGER.warning(
                "refused %s for %s (valid: %s)",
                repr(raw)[:LOG_VALUE_CHARS],
                name,
                spec.range_text,
            )
            with self._lock:
                handle.value = self._values[name]
            return None
        with self._lock:
            self._raw[name] = raw
            self._schedule_correction(name, safe if safe != raw else None)
            changed = safe != self._values[name]
            self._values[name] = safe
        if changed:
            self._on_change(name, safe)
        return safe

    def _schedule_correction(self, name: str, clamped: Any | None) -> None:
        """Write ``clamped`` back once the user pauses (None: nothing to correct)."""
        previous = self._timers.pop(name, None)
        if previous is not None:
            previous.cancel()
        if clamped is None:
            return
        timer = threading.Timer(TYPING_PAUSE_S, self._correct)
        # The timer names itself: one that fired just as a newer value replaced it (and waited
        # for the lock meanwhile) must not write back, even when the newer value clamps alike.
        timer.args = (name, clamped, timer)
        timer.daemon = True
        self._timers[name] = timer
        timer.start()

    def _raw_of(self, name: str) -> float:
        raw = self._raw.get(name)
        return float(raw) if isinstance(raw, (int, float)) else math.nan

    def _correct(self, name: str, clamped: Any, timer: threading.Timer | None = None) -> None:
        with self._lock:
            scheduled = self._timers.get(name)
            if self._closed or scheduled is None or self._values[name] != clamped:
                return
            if timer is not None and scheduled is not timer:
                return  # a newer value's timer is due instead
            del self._timers[name]
        spec = self._specs[name]
        handle = self.handles[name]
        handle.value = clamped
        label = spec.display_label if spec.kind == "float" else spec.label
        within = spec.low <= self._raw_of(name) <= spec.high
        handle.label = f"{label} · " + (
            "a whole number" if spec.whole and within else f"kept within {spec.range_text}"
        )
        restore = threading.Timer(NOTE_S, lambda: setattr(handle, "label", label))
        restore.daemon = True
        with self._lock:
            if self._closed:
                return
            self._timers[f"{name}/label"] = restore
        restore.start()

    def close(self) -> None:
        """Cancel pending write-backs (the tab is going)."""
        with self._lock:
            self._closed = True
            for timer in self._timers.values():
                timer.cancel()
            self._timers.clear()


class UpdateGate:
    """Lets a widget's updates through until it is closed, and never one after.

    For widgets that outlive what updates them (a lesson's status line, scope and report, kept
    for the next lesson): :meth:`close` waits for an update in progress, so once it returns the
    old lesson can send nothing more to them.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._open = True

    @contextlib.contextmanager
    def update(self) -> Iterator[bool]:
        """``with gate.update() as is_open:`` update the widget only if ``is_open``."""
        with self._lock:
            yield self._open

    def close(self) -> None:
        with self._lock:
            self._open = False
