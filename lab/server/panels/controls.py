"""A lesson's part of the left panel, under the tab's heading, picker and status line (see
:mod:`lab.server.frame`): what to try first, the Run buttons with the push's settings, the
parameter folders, the challenges and the downloads' folder; and what it writes in the status
line."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import viser

from lab.lesson import TAB_BUTTONS, Lesson, LiveAction, first_steps
from lab.parameters import param_specs, params_as_dict
from lab.server.panels.report_view import challenges_markdown
from lab.server.widgets import ParamChange, ParamControls, UpdateGate

#: The Run buttons.
RESET, NEW_STEP, PUSH = TAB_BUTTONS
#: Parameter folders open on arrival (besides the first two, which always are).
OPEN_GROUPS = ("Controller", "Parameters")
#: How long a notice stays in the status line [s].
NOTICE_S = 12.0


class ControlsPanel:
    """The widgets of a lesson in the left panel (the push's own widgets are added by the caller
    inside the actions folder, see :attr:`actions_folder`).

    Args:
        gui: The tab's GUI API.
        lesson: The lesson.
        params: Its initial parameters.
        status: The tab's status line (kept across lessons).
        on_change: Called with (name, safe value) after a valid parameter change.
        on_action: Called with a Run button's name (Reset, New step, Push).
        current_params: ``() -> the tab's parameters now`` (a live action reads them).
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        lesson: Lesson[Any, Any],
        params: Any,
        status: Any,
        on_change: ParamChange,
        on_action: Callable[[str], None],
        current_params: Callable[[], Any] | None = None,
    ) -> None:
        self.status = status
        self._current_params = current_params or (lambda: params)
        self._status_gate = UpdateGate()
        self._notice: tuple[float, str] = (0.0, "")
        self._widgets: list[Any] = []
        self._buttons: list[Any] = []
        steps = first_steps(lesson.narrative, count=1, section=f"`{lesson.name}`")
        if steps:
            self._widgets.append(
                gui.add_markdown(f"**What to try first:** {steps[0]} *(more in the Lesson tab)*")
            )
        self.actions_folder = self._folder(gui, "Actions")
        with self.actions_folder:
            actions = (RESET, NEW_STEP, PUSH) if lesson.new_step else (RESET, PUSH)
            buttons = gui.add_button_group("Run", options=actions)
            self._buttons.append(buttons)
            buttons.on_click(
                lambda event: (
                    on_action(event.target.value) if event.target.value in actions else None
                )
            )
            live = {action.label: action for action in lesson.live_actions}
            if live:
                live_buttons = gui.add_button_group("Now", options=tuple(live))
                self._buttons.append(live_buttons)
                live_buttons.on_click(
                    lambda event: (
                        self.act(live[event.target.value]) if event.target.value in live else None
                    )
                )
        specs = param_specs(lesson.params_type)
        values = params_as_dict(params)
        self.controls: dict[str, ParamControls] = {}
        groups = tuple(dict.fromkeys(spec.group for spec in specs))
        for group in groups:
            opened = group in OPEN_GROUPS or group in groups[:2]
            with self._folder(gui, group, expand_by_default=opened):
                group_specs = tuple(spec for spec in specs if spec.group == group)
                self.controls[group] = ParamControls(gui, group_specs, values, on_change)
        with self._folder(gui, "Challenges"):
            self.challenges = gui.add_markdown(challenges_markdown(None))
        self.downloads_folder = self._folder(gui, "Downloads")

    def _folder(self, gui: viser.GuiApi, label: str, expand_by_default: bool = True) -> Any:
        folder = gui.add_folder(label, expand_by_default=expand_by_default)
        self._widgets.append(folder)
        return folder

    def receive(self, name: str, raw: object) -> Any | None:
        """A value for parameter ``name`` as if from its widget (validated the same way)."""
        for controls in self.controls.values():
            if name in controls.handles:
                return controls.receive(name, raw)
        return None

    def act(self, action: LiveAction[Any]) -> None:
        """A live action: each parameter it changes is set through its own widget (validated
        and applied as if the student had moved it; the widget shows the new value)."""
        self._set_values(action.changes(self._current_params()))
        if action.notice:
            self.notify(action.notice)

    def make_read_only(self) -> None:
        """Hide the buttons and grey out every parameter widget (a tab that follows another's
        session: what it sends is refused anyway, see :mod:`lab.server.follower`)."""
        for button in self._buttons:
            button.visible = False  # (viser cannot grey out a button group)
        for controls in self.controls.values():
            for handle in controls.handles.values():
                handle.disabled = True

    def show_values(self, params: Any) -> None:
        """Put ``params``' values on the widgets (a followed session's newest values)."""
        self._set_values(params_as_dict(params))

    def _set_values(self, values: Mapping[str, Any]) -> None:
        """Set each named parameter's widget (its callback runs, as for the student's move)."""
        for name, value in values.items():
            for controls in self.controls.values():
                if name in controls.handles:
                    controls.handles[name].value = value

    def notify(self, text: str) -> None:
        """Show ``text`` under the status line for :data:`NOTICE_S` seconds."""
        self._notice = (time.perf_counter() + NOTICE_S, text)

    def alert(self, client: viser.ClientHandle, title: str, text: str) -> None:
        """Tell the student: a red notification, and the same under the status line."""
        self.notify(f"**{title}.** {text}")
        client.add_notification(title, text, color="red", auto_close_seconds=10)

    def show_live(self, time_s: float, real_time_factor: float, source: str = "Live") -> None:
        """The status line: the live arm's clock and how fast it runs (``source`` says whose),
        and the notice while it lasts."""
        live = f"{source}: t = {time_s:.1f} s"
        if math.isfinite(real_time_factor):
            live += f", {real_time_factor:.2f}× real time"
        until, notice = self._notice
        with self._status_gate.update() as is_open:
            if is_open:
                self.status.content = f"{live}\n\n{notice}" if time.perf_counter() < until else live

    def close(self) -> None:
        """The lesson is going: its pending write-backs are dropped and the status line (which
        stays for the next lesson) is no longer written."""
        self._status_gate.close()
        for controls in self.controls.values():
            controls.close()

    def remove(self) -> None:
        """Remove this lesson's widgets from the left panel (after :meth:`close`)."""
        for widget in self._widgets:
            widget.remove()
