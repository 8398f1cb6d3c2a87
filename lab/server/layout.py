"""One lesson's page in a tab, built from its declaration into the tab's frame (see
:mod:`lab.server.frame`): its controls under the frame's heading on the left, its report and
live scope on the frame's Report tab, and its experiments, sweep and lesson text in tabs of its
own beside it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import viser

from lab.server.frame import TabFrame
from lab.server.panels.context import TabContext
from lab.server.panels.controls import ControlsPanel
from lab.server.panels.downloads import DownloadsPanel
from lab.server.panels.experiments import ExperimentsPanel
from lab.server.panels.report_view import ReportView
from lab.server.panels.scope import ScopePanel
from lab.server.panels.sweep import SweepPanel
from lab.server.push import LivePush
from lab.server.widgets import ParamChange


@dataclass
class TabLayout:
    """The panels of one lesson in a tab.

    Attributes:
        tabs: The lesson's own tabs of the right-hand panel (the frame's Report tab is not one).
    """

    controls: ControlsPanel
    push: LivePush
    report: ReportView
    scope: ScopePanel
    experiments: ExperimentsPanel | None
    sweep: SweepPanel | None
    downloads: DownloadsPanel
    tabs: tuple[viser.GuiTabHandle, ...]

    def close(self) -> None:
        """Stop every update this lesson makes to the frame's widgets, and its pending
        write-backs (the lesson's threads have stopped or are stopping)."""
        self.report.close()
        self.scope.close()
        self.controls.close()
        self.push.controls.close()

    def remove(self) -> None:
        """Remove this lesson's own widgets: its tabs and its part of the left panel."""
        for tab in self.tabs:
            tab.remove()
        self.controls.remove()


def build_tab(
    context: TabContext,
    frame: TabFrame,
    on_change: ParamChange,
    on_action: Callable[[str], None],
    read_only: bool = False,
) -> TabLayout:
    """Add every panel of ``context.lesson`` to the tab's frame. ``read_only``: a tab that
    follows another's session (its widgets greyed out, no sweep of its own)."""
    client, lesson = context.client, context.lesson
    gui = client.gui
    frame.show_lesson(lesson)
    controls = ControlsPanel(
        gui, lesson, context.params(), frame.status, on_change, on_action, context.params
    )
    with controls.actions_folder:
        push = LivePush(gui, lesson, context.model)
    if read_only:
        controls.make_read_only()
        for handle in push.controls.handles.values():
            handle.disabled = True
    report = ReportView(client, frame.report_image, controls.challenges)
    scope = ScopePanel(
        client,
        frame.scope_chart,
        lesson.scope_for(context.params()),
        None if lesson.scope_of is None else lambda: lesson.scope_for(context.params()),
    )
    tabs = []
    experiments = None
    if lesson.experiments:
        tabs.append(frame.panel.add_tab("Experiments", viser.Icon.FLASK))
        with tabs[-1]:
            experiments = ExperimentsPanel(gui, context, read_only)
    sweep = None
    if not read_only:
        tabs.append(frame.panel.add_tab("Sweep", viser.Icon.CHART_DOTS))
        with tabs[-1]:
            sweep = SweepPanel(gui, context)
    tabs.append(frame.panel.add_tab("Lesson", viser.Icon.BOOK))
    with tabs[-1]:
        gui.add_markdown(lesson.narrative)
    with controls.downloads_folder:
        downloads = DownloadsPanel(gui, client, lesson, lambda: report.last, context.executor)
    return TabLayout(controls, push, report, scope, experiments, sweep, downloads, tuple(tabs))
