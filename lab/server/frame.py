"""What one browser tab keeps across lesson switches: the heading, the lesson picker and the
status line at the top of the left panel, and the right-hand panel with its Report tab, which
holds the report image and the live scope's chart.

They are kept, not rebuilt, because of two things viser's client (1.1.1) does:

* A panel docked next to a column that is still there gets the dock's default 300 px
  (``dock/widthReconciliation.ts``: a "new column joining existing content" takes
  ``DEFAULT_REGION_PX``), and the width sent with it is overwritten when that commit is
  reconciled. So the right-hand panel is made and docked once, and its first tab (Report) never
  changes: a lesson's other tabs come and go inside the same column, which keeps its width.
* The page applies the GUI updates of one batch after that batch's removals
  (``MessageHandler.tsx``), so an update that arrives together with its widget's removal is an
  error in the console. The widgets the live arm and the report worker update (status line,
  scope chart, report image) are therefore never removed; the next lesson re-dresses them.

The report panel takes :data:`REPORT_PANEL_SHARE` of the window, within
:data:`REPORT_PANEL_WIDTH_PX` … :data:`REPORT_PANEL_MAX_WIDTH_PX`. viser reports the canvas in
device pixels (CSS pixels × ``devicePixelRatio``, which viser lowers further on a slow machine),
so the window's width in CSS pixels is measured (:func:`window_width_px`): the first camera
message gives the whole window (nothing is docked yet), a later one the canvas once the controls
have docked on the left. The report panel stays hidden until then, so that only the controls can
have narrowed the canvas.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from lab.lesson import Lesson
from lab.server.page_link import run_script
from lab.server.panels.report_view import BLANK_IMAGE, REPORT_IMAGE_LABEL

#: Width of the docked control panel (left) [px], and what docking it takes from the canvas:
#: its width and its divider (4 px, measured in Chromium with viser 1.1.1).
CONTROL_PANEL_WIDTH_PX = 380
CONTROL_PANEL_FOOTPRINT_PX = CONTROL_PANEL_WIDTH_PX + 4
#: The report panel (right): its share of the window, and its width limits [px]. The report is
#: drawn 800 px wide, so a wider panel would only blur it.
REPORT_PANEL_SHARE = 0.4
REPORT_PANEL_WIDTH_PX = 560
REPORT_PANEL_MAX_WIDTH_PX = 840
#: The scope chart's padding (top, right, bottom, left) [px]: room above the top axis label.
SCOPE_PADDING_PX = (12, 24, 0, 0)
#: The projector layout (:mod:`lab.server.classroom`): one column on the left, the controls
#: above the report [px], so that the 3D view keeps more than half of a 1280 px screen; and the
#: text scale of the page and of the report image (:func:`lab.plots.render.new_figure`).
PROJECTOR_COLUMN_PX = 560
PROJECTOR_TEXT_SCALE = 1.25
#: How long the report panel waits for the canvas size before it shows at its narrowest [s]
#: (a page that never reports one, or a very slow one: a page busy compiling software WebGL
#: shaders on a loaded machine measured itself after more than 6 s in CI).
PANEL_SIZE_WAIT_S = 20.0


def window_width_px(
    full: tuple[float, float], narrowed: tuple[float, float], taken_px: float
) -> float | None:
    """The window's width [CSS px] from two canvas sizes (width, height) [device px]: the whole
    window, and the canvas after a docked panel took ``taken_px`` CSS px of its width.

    The canvas keeps the window's height, and aspect ratios do not depend on the pixel ratio
    (which may change between the two): ``w0/h0 = W/H`` and ``w1/h1 = (W − taken)/H`` give
    ``H = taken / (w0/h0 − w1/h1)`` and ``W = H · w0/h0``.

    Returns:
        None when the second canvas is not narrower by at least 1 % (the panel has not docked
        yet, or the size was read before the canvas was resized) or a size is unusable.
    """
    (w0, h0), (w1, h1) = full, narrowed
    sizes = (w0, h0, w1, h1)
    if not all(math.isfinite(size) and size > 0 for size in sizes):
        return None
    full_aspect, narrowed_aspect = w0 / h0, w1 / h1
    if full_aspect - narrowed_aspect < 0.01 * full_aspect:
        return None
    return taken_px * full_aspect / (full_aspect - narrowed_aspect)


def report_panel_width_px(window_px: float | None) -> int:
    """The report panel's width [px] in a window ``window_px`` wide (None: not known)."""
    if window_px is None or not math.isfinite(window_px):
        return REPORT_PANEL_WIDTH_PX
    share = REPORT_PANEL_SHARE * window_px
    return round(min(max(share, REPORT_PANEL_WIDTH_PX), REPORT_PANEL_MAX_WIDTH_PX))


class TabFrame:
    """The parts of one tab that stay while its lessons change.

    Args:
        client: The tab.
        lesson_titles: name → title of every lesson, in menu order.
        first_lesson: The name of the lesson the tab opens with (the picker shows it).
        on_pick_lesson: Called (on viser's thread pool) when the user picks a lesson; the
            newest pick is :meth:`picked_lesson`.
        projector: The projector layout: larger text, and the controls and the report in one
            column on the left (the 3D view takes the rest of the screen).

    Attributes:
        heading: The lesson's title and summary (left panel).
        picker: The Lesson dropdown.
        link: The link to the tab's current setup (under the picker).
        status: The live arm's status line.
        panel: The right-hand panel.
        report_image: The report image (Report tab).
        scope_chart: The live scope's uPlot chart (Report tab), re-dressed by each lesson.
        switch_lock: Held while the tab's lesson is switched or closed.
        report_text_scale: How much larger the report's text is drawn than normal
            (:data:`PROJECTOR_TEXT_SCALE` in the projector layout, else 1).
    """

    def __init__(
        self,
        client: viser.ClientHandle,
        lesson_titles: dict[str, str],
        first_lesson: str,
        on_pick_lesson: Callable[[], None],
        projector: bool = False,
    ) -> None:
        self.client = client
        self.switch_lock = threading.Lock()
        self.report_text_scale = PROJECTOR_TEXT_SCALE if projector else 1.0
        self._names = {title: name for name, title in lesson_titles.items()}
        gui = client.gui
        full_canvas = (client.camera.image_width, client.camera.image_height)
        gui.main_panel.dock_left()
        gui.main_panel.set_width(PROJECTOR_COLUMN_PX if projector else CONTROL_PANEL_WIDTH_PX)
        self.heading = gui.add_markdown("")
        self.picker = gui.add_dropdown(
            "Lesson", options=tuple(self._names), initial_value=lesson_titles[first_lesson]
        )
        self._quiet = False  # the picker is being set by the server, not picked by the user
        self.picker.on_update(lambda _: None if self._quiet else on_pick_lesson())
        self.link = gui.add_markdown("")
        self.status = gui.add_markdown("Starting…")
        self.panel = gui.add_panel(visible=projector)  # else shown once its width is known
        if projector:
            self.panel.dock_below(gui.main_panel)
        else:
            self.panel.dock_right()
        with self.panel.add_tab("Report", viser.Icon.CHART_LINE):
            self.report_image = gui.add_image(
                BLANK_IMAGE, label=REPORT_IMAGE_LABEL, format="jpeg", jpeg_quality=88
            )
            self.scope_chart = gui.add_uplot(
                data=(np.zeros(2), np.zeros(2)),
                series=({"label": "t"}, {"label": "—"}),
                title="Live scope",
                aspect=2.2,
                padding=SCOPE_PADDING_PX,
            )
        self._sizer = None if projector else _PanelSizer(client, self.panel, full_canvas)
        if projector:
            run_script(client, projector_script(PROJECTOR_TEXT_SCALE))

    def show_lesson(self, lesson: Lesson[Any, Any]) -> None:
        """Head the tab with ``lesson`` (the picker already shows it: the user picked it, and
        assigning its value would call its callback)."""
        self.heading.content = f"## {lesson.title}\n{lesson.summary}"
        self.status.content = "Starting…"

    def show_picked(self, lesson: Lesson[Any, Any]) -> None:
        """Show ``lesson`` in the picker without it counting as the user's pick (a link asked
        for it)."""
        self._quiet = True  # viser calls the picker's callbacks inside the assignment
        try:
            self.picker.value = lesson.title
        finally:
            self._quiet = False

    def show_link(self, query: str) -> None:
        """Offer the link (``lesson=…&kp=…``) that reopens the tab's current setup."""
        # (no emoji: a browser without an emoji font draws a box)
        self.link.content = f"[Link to this setup](?{query}) · reload or share it"

    def picked_lesson(self) -> str | None:
        """The name of the lesson the picker shows (the newest the user picked)."""
        value = self.picker.value
        return self._names.get(value) if isinstance(value, str) else None

    def close(self) -> None:
        """The tab is gone: stop waiting for its canvas size."""
        if self._sizer is not None:
            self._sizer.close()


def projector_script(scale: float) -> str:
    """The script that scales the page's text (viser's widgets are sized in ``rem``)."""
    return f"document.documentElement.style.fontSize = '{100 * scale:.0f}%';"


class _PanelSizer:
    """Shows the hidden report panel at its width once the controls' docking has narrowed the
    canvas (or after :data:`PANEL_SIZE_WAIT_S` at :data:`REPORT_PANEL_WIDTH_PX`)."""

    def __init__(
        self, client: viser.ClientHandle, panel: viser.PanelHandle, full: tuple[int, int]
    ) -> None:
        self._client = client
        self._panel = panel
        self._full = full
        self._lock = threading.Lock()
        self._done = False
        self._timer = threading.Timer(PANEL_SIZE_WAIT_S, self._show, args=(None,))
        self._timer.daemon = True
        client.camera.on_update(self._on_camera)
        self._timer.start()

    def _on_camera(self, camera: viser.CameraHandle) -> None:
        if self._done:  # read without the lock: a stale False only costs a computation
            return
        narrowed = (camera.image_width, camera.image_height)
        window = window_width_px(self._full, narrowed, CONTROL_PANEL_FOOTPRINT_PX)
        if window is not None:
            self._show(window)

    def _show(self, window_px: float | None) -> None:
        with self._lock:
            if self._done:
                return
            self._done = True
        self._timer.cancel()
        with self._client.atomic():
            self._panel.set_width(report_panel_width_px(window_px))
            self._panel.visible = True

    def close(self) -> None:
        with self._lock:
            self._done = True
        self._timer.cancel()
