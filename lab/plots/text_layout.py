"""Where a figure's texts collide: two texts drawn over each other, or a text cut by the figure's
edge. A report is a fixed layout (:mod:`lab.plots.render`), laid out by hand for its text size;
this finds what a longer value, a larger text scale or a new panel broke.

Only what is drawn counts: tick labels of ticks inside the view, texts of visible artists on
visible axes with their axis lines on, non-empty strings.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from matplotlib.axes import Axes
from matplotlib.axis import Tick
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.text import Text

from lab.plots.render import all_artists_drawn

#: Overlaps up to this size [px] in either direction are not collisions (glyph boxes include
#: some empty space around the ink).
TOLERANCE_PX = 2.0


@dataclass(frozen=True)
class TextCollision:
    """Two texts drawn over each other (``second`` set), or one cut by the figure's edge."""

    first: str
    second: str | None
    #: The overlap's width and height [px], or how far the text passes the edge.
    overlap_px: tuple[float, float]

    def __str__(self) -> str:
        width, height = self.overlap_px
        if self.second is None:
            return f"{self.first!r} passes the figure's edge by {max(width, height):.0f} px"
        return f"{self.first!r} and {self.second!r} overlap by {width:.0f} × {height:.0f} px"


def text_collisions(figure: Figure, tolerance_px: float = TOLERANCE_PX) -> list[TextCollision]:
    """Every pair of drawn texts of ``figure`` that overlap, and every drawn text the figure's
    edge cuts, by more than ``tolerance_px``."""
    with all_artists_drawn(figure):
        figure.canvas.draw()
        renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
        boxes = [(_label(text), text.get_window_extent(renderer)) for text in _drawn_texts(figure)]
    boxes = [(label, box) for label, box in boxes if box.width >= 1 and box.height >= 1]
    collisions: list[TextCollision] = []
    width, height = figure.bbox.width, figure.bbox.height
    for label, box in boxes:
        past = max(-box.x0, -box.y0, box.x1 - width, box.y1 - height)
        if past > tolerance_px:
            collisions.append(TextCollision(label, None, (past, past)))
    for (first, a), (second, b) in itertools.combinations(boxes, 2):
        overlap = (min(a.x1, b.x1) - max(a.x0, b.x0), min(a.y1, b.y1) - max(a.y0, b.y0))
        if min(overlap) > tolerance_px:
            collisions.append(TextCollision(first, second, overlap))
    return collisions


def _label(text: Text) -> str:
    content = " ".join(text.get_text().split())
    return content if len(content) <= 40 else content[:39] + "…"


def _drawn_texts(figure: Figure) -> list[Text]:
    hidden: set[int] = set()
    for axes in figure.get_children():
        if isinstance(axes, Axes):
            hidden |= _hidden_axis_texts(axes)
    for subfigure in figure.subfigs:
        for axes in subfigure.axes:
            hidden |= _hidden_axis_texts(axes)
    legends = list(figure.legends)
    legends += [legend for axes in figure.axes if (legend := axes.get_legend()) is not None]
    return [
        text
        for text in figure.findobj(Text)
        if id(text) not in hidden and text.get_text().strip() and _shown(text, legends)
    ]


def _hidden_axis_texts(axes: Axes) -> set[int]:
    """The ids of the axes' tick labels (and axis labels) that are not drawn."""
    hidden: set[int] = set()
    for axis in (axes.xaxis, axes.yaxis):
        ticks = axis.get_major_ticks() + axis.get_minor_ticks()
        hidden |= {id(label) for tick in ticks for label in (tick.label1, tick.label2)}
        if not (axes.get_visible() and axes.axison and axis.get_visible()):
            hidden |= {id(axis.label), id(axis.get_offset_text())}
            continue
        # the ticks inside the view, placed as a draw places them (matplotlib's own method)
        drawn: list[Tick] = getattr(axis, "_update_ticks")()  # noqa: B009
        for tick in drawn:
            hidden -= {id(label) for label in (tick.label1, tick.label2) if label.get_visible()}
    return hidden


def _shown(text: Text, legends: list[Legend]) -> bool:
    if not text.get_visible():
        return False
    axes = text.axes
    if axes is not None and not axes.get_visible():
        return False
    # a legend's texts are children of a legend that may be hidden
    return not any(
        not legend.get_visible() and (text in legend.get_texts() or text is legend.get_title())
        for legend in legends
    )
