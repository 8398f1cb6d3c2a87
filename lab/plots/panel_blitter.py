"""A blitter that redraws the background of the panels whose view changed, not the figure's.

:class:`~lab.plots.render.BlittedFigure` redraws the whole background when its view changes;
on the pole-placement report (its first user) one redraw is ~120-170 ms, most of it text (tick labels, four legends, the
pole map's grid labels). A ωn step moves the torque, velocity and pole-map views (the torque
grows with ωn², the velocity and the poles with ωn) but seldom the angle's; a step of another
slider usually moves one panel. So each panel (an axes with its ticks, labels, title, legend)
keeps its own view and owns a cell of the figure, a rectangle no other panel draws into: a
panel whose view changed has its cell cleared to the figure's colour and is drawn again there,
over the stored background. Where its axis labels or title then reach out of the cell (wide
tick labels push a label over), or a neighbour's reach into it, the whole background is drawn
instead. The image is the full
draw's (tests/test_fast_reports_poles.py).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backend_bases import RendererBase
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox, BboxBase

from lab.plots.render import draw_changing

#: A cell in whole pixels of the canvas: (x0, y0, x1, y1), y up from the bottom.
PixelBox = tuple[int, int, int, int]


class PanelBlitter:
    """A :class:`~lab.plots.render.Blitter` whose background is redrawn panel by panel.

    Usage (a report's draw, with the same figure again and again)::

        blitted = PanelBlitter(figure, cells_of, changing=[line, ...])
        register_blitter(figure, blitted)
        ...                                                     # each run:
        blitted.views = {angle_axes: (low, high), poles_axes: pole_map.view}

    Args:
        figure: The figure (a fixed layout, over the figure's own colour).
        cells_of: Each panel's cell in display pixels, given the renderer of a full draw: the
            rectangle holding everything the panel draws (its ticks, labels, title, legend) at
            any of its views, and nothing any other panel draws. Asked after each full draw.
        changing: The artists drawn over the background on every rasterisation, in order.
    """

    def __init__(
        self,
        figure: Figure,
        cells_of: Callable[[RendererBase], Mapping[Axes, Bbox]],
        changing: Sequence[Artist],
    ) -> None:
        self.figure = figure
        self.cells_of = cells_of
        self.changing = list(changing)
        #: Each panel's view: what shapes its background (its limits, title, legend labels).
        self.views: dict[Axes, Hashable] = {}
        self._background: Any = None
        self._drawn: dict[Axes, Hashable] = {}
        self._cells: dict[Axes, PixelBox] = {}
        self._texts: dict[Axes, list[Bbox]] = {}
        self.set_animated(True)

    def set_animated(self, animated: bool) -> None:
        for artist in self.changing:
            artist.set_animated(animated)
        self._background = None

    def blit(self, canvas: FigureCanvasAgg) -> None:
        """Restore the background and redraw the panels whose view changed (the whole
        background the first time); then draw the changing artists over it."""
        renderer = canvas.get_renderer()
        stale = [axes for axes in self.views if self._drawn.get(axes) != self.views[axes]]
        if self._background is None or any(axes not in self._cells for axes in stale):
            self._draw_background(canvas)
        elif stale and not self._reaches_a_neighbour(stale):
            canvas.restore_region(self._background)
            pixels = np.asarray(canvas.buffer_rgba())
            colour = np.round(np.array(to_rgba(self.figure.get_facecolor())) * 255)
            height = pixels.shape[0]
            for axes in stale:
                x0, y0, x1, y1 = self._cells[axes]
                pixels[height - y1 : height - y0, x0:x1] = colour  # rows count down from the top
                axes.draw(renderer)
            if all(self._stays_in_its_cell(axes, renderer) for axes in stale):
                self._keep_background(canvas)
                for axes in stale:
                    self._texts[axes] = _moving_texts(axes, renderer)
            else:  # e.g. wide tick labels pushed an axis label over its neighbour: draw it all
                self._draw_background(canvas)
        elif stale:
            self._draw_background(canvas)
        else:
            canvas.restore_region(self._background)
        draw_changing(self.changing, canvas)

    def _draw_background(self, canvas: FigureCanvasAgg) -> None:
        canvas.draw()  # animated artists are skipped: this is the background
        renderer = canvas.get_renderer()
        self._cells = {
            axes: _pixel_box(cell, self.figure.bbox)
            for axes, cell in self.cells_of(renderer).items()
        }
        self._texts = {axes: _moving_texts(axes, renderer) for axes in self._cells}
        self._keep_background(canvas)

    def _stays_in_its_cell(self, axes: Axes, renderer: RendererBase) -> bool:
        """Whether what moves with a panel's view — its axis labels (beyond its tick labels)
        and its title — was drawn inside its cell (the legends stay where the cells were
        measured)."""
        x0, y0, x1, y1 = self._cells[axes]
        return all(
            box.x0 >= x0 and box.y0 >= y0 and box.x1 <= x1 and box.y1 <= y1
            for box in _moving_texts(axes, renderer)
        )

    def _reaches_a_neighbour(self, stale: list[Axes]) -> bool:
        """Whether the axis labels and titles as last drawn cross a cell to redraw: another
        panel's reaching into it (clearing the cell would erase them), or its own reaching out
        of it (clearing would leave them)."""
        for axes in stale:
            x0, y0, x1, y1 = self._cells[axes]
            for other, boxes in self._texts.items():
                for box in boxes:
                    inside = box.x0 >= x0 and box.y0 >= y0 and box.x1 <= x1 and box.y1 <= y1
                    apart = box.x1 <= x0 or x1 <= box.x0 or box.y1 <= y0 or y1 <= box.y0
                    if not (inside if other is axes else apart):
                        return True
        return False

    def _keep_background(self, canvas: FigureCanvasAgg) -> None:
        self._background = canvas.copy_from_bbox(self.figure.bbox)
        self._drawn = dict(self.views)


def _moving_texts(axes: Axes, renderer: RendererBase) -> list[Bbox]:
    """The extents of a panel's axis labels and title, which its tick labels and (with an
    equal aspect) its limits move."""
    texts = (axes.xaxis.label, axes.yaxis.label, axes.title)
    return [
        text.get_window_extent(renderer) for text in texts if text.get_visible() and text.get_text()
    ]


def _pixel_box(cell: BboxBase, figure_box: BboxBase) -> PixelBox:
    """``cell`` to whole pixels (rounded to the nearest: neighbouring cells share an edge),
    inside the figure."""
    width, height = round(figure_box.width), round(figure_box.height)
    return (
        max(0, round(cell.x0)),
        max(0, round(cell.y0)),
        min(width, round(cell.x1)),
        min(height, round(cell.y1)),
    )
