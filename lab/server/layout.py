"""One tab's page, built from the lesson's declaration: the controls docked left, the report,
live scope, experiments, sweep and lesson text in tabs docked right."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import viser

from lab.server.panels.context import TabContext
from lab.server.panels.controls import ControlsPanel
from lab.server.panels.downloads import DownloadsPanel
from lab.server.panels.experiments import ExperimentsPanel
from lab.server.panels.report_view import ReportView
from lab.server.panels.scope import ScopePanel
from lab.server.panels.sweep import SweepPanel
from lab.server.push import LivePush
from lab.server.widgets import ParamChange

#: Widths of the docked control panel (left) and report panel (right) [px].
CONTROL_PANEL_WIDTH_PX = 380
REPORT_PANEL_WIDTH_PX = 560


@dataclass
class TabLayout:
    """The panels of one tab."""

    controls: ControlsPanel
    push: LivePush
    report: ReportView
    scope: ScopePanel
    experiments: ExperimentsPanel | None
    sweep: SweepPanel
    downloads: DownloadsPanel
    panel: Any

    def widgets(self, gui: viser.GuiApi) -> tuple[Any, ...]:
        """Every widget this lesson put in the tab: its tabs of the right-hand panel and the
        top-level widgets of the left one (not the panel itself, which a lesson switch keeps:
        a docked panel whose tabs all go, or that is made anew, can come back at viser's
        narrow default width)."""
        root = gui._container_handle_from_uuid["root"]
        return (*self.panel._tab_handles, *root._children.values())

    def place_panels(self, gui: viser.GuiApi) -> None:
        """Dock the controls left and the report panel right, at their widths."""
        self.panel.dock_right()
        self.panel.set_width(REPORT_PANEL_WIDTH_PX)
        gui.main_panel.dock_left()
        gui.main_panel.set_width(CONTROL_PANEL_WIDTH_PX)


def build_tab(
    context: TabContext,
    lesson_names: dict[str, str],
    on_pick_lesson: Callable[[str], None],
    on_change: ParamChange,
    on_action: Callable[[str], None],
    panel: viser.PanelHandle | None = None,
) -> TabLayout:
    """Add every panel of ``context.lesson`` to the tab.

    Args:
        panel: The right-hand panel of the lesson shown before in this tab, kept across a
            lesson switch (see :meth:`TabLayout.remove`); None makes a new one.
    """
    client, lesson = context.client, context.lesson
    gui = client.gui
    controls = ControlsPanel(
        gui, lesson, context.params(), lesson_names, on_pick_lesson, on_change, on_action
    )
    with controls.actions_folder:
        push = LivePush(gui, lesson, context.model)
    kept = panel is not None
    panel = panel if panel is not None else gui.add_panel()
    with panel.add_tab("Report", viser.Icon.CHART_LINE):
        report = ReportView(gui, controls.challenges)
        scope = ScopePanel(gui, lesson.scope)
    experiments = None
    if lesson.experiments:
        with panel.add_tab("Experiments", viser.Icon.FLASK):
            experiments = ExperimentsPanel(gui, context)
    with panel.add_tab("Sweep", viser.Icon.CHART_DOTS):
        sweep = SweepPanel(gui, context)
    with panel.add_tab("Lesson", viser.Icon.BOOK):
        gui.add_markdown(lesson.narrative)
    with controls.downloads_folder:
        downloads = DownloadsPanel(gui, client, lesson, lambda: report.last, context.executor)
    layout = TabLayout(controls, push, report, scope, experiments, sweep, downloads, panel)
    if not kept:  # placing a docked panel again collapses it to viser's default width
        layout.place_panels(gui)
    return layout
