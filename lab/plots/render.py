"""Figures without pyplot: create, rasterise and encode on the Agg canvas.

pyplot keeps a process-global figure registry that is unsafe from server threads; a
:class:`matplotlib.figure.Figure` with its own Agg canvas is not.

A plot on the interactive path can register a :class:`Blitter` for its figure: its static part
(axes, ticks, labels, legends) is then rasterised once and restored from a copy, and only the
artists that change are drawn again — 7–10 ms instead of ~70 ms.
"""

from __future__ import annotations

import io
import math
from collections.abc import Hashable, Sequence
from typing import Any, Protocol

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from lab.plots.text_cache import TextCachingCanvasAgg

#: Report figure size [inches] and resolution [dpi]: 800 × 500 px.
REPORT_SIZE_IN = (8.0, 5.0)
REPORT_DPI = 100


def new_figure(
    size_in: tuple[float, float] = REPORT_SIZE_IN, dpi: float = REPORT_DPI, text_scale: float = 1.0
) -> Figure:
    """A blank figure attached to its own Agg canvas.

    Args:
        size_in: Its size [inches] at ``text_scale`` 1.
        dpi: Its resolution [dots per inch] at ``text_scale`` 1.
        text_scale: How many times larger its text (and every line width, both given in points)
            is against the figure: the image keeps its pixels, the figure is ``size_in /
            text_scale`` inches at ``dpi × text_scale`` (the projector layout's report,
            :mod:`lab.server.frame`). A layout reads it through :func:`scaled_layout`.
    """
    if not (math.isfinite(text_scale) and 0.5 <= text_scale <= 3.0):
        raise ValueError(f"text_scale must be within 0.5 … 3, got {text_scale!r}")
    figure = Figure(
        figsize=(size_in[0] / text_scale, size_in[1] / text_scale),
        dpi=dpi * text_scale,
        layout="constrained",
    )
    TextCachingCanvasAgg(figure)  # each text rasterised once, then pasted (:mod:`.text_cache`)
    figure_state(figure)[_TEXT_SCALE] = text_scale
    return figure


def text_scale(figure: Figure) -> float:
    """The figure's text scale (:func:`new_figure`; 1 for a figure made elsewhere)."""
    return float(figure_state(figure).get(_TEXT_SCALE, 1.0))


def scaled_layout(figure: Figure, **fractions: float) -> dict[str, float]:
    """A fixed layout's margins and gaps (``left``, ``right``, ``top``, ``bottom``, ``wspace``,
    ``hspace``, as :meth:`~matplotlib.figure.Figure.subplots_adjust` and
    :meth:`~matplotlib.figure.Figure.add_gridspec` take them), given as on a figure of text
    scale 1, for ``figure``: what a margin holds (tick labels, axis labels, titles) is
    :func:`text_scale` times larger there, so each margin and gap grows by that factor.

    >>> figure = new_figure(text_scale=1.25)
    >>> scaled_layout(figure, left=0.08, right=0.98)
    {'left': 0.1, 'right': 0.975}
    """
    scale = text_scale(figure)
    layout: dict[str, float] = {}
    for name, fraction in fractions.items():
        if name in ("left", "bottom", "wspace", "hspace"):
            layout[name] = round(fraction * scale, 6)
        elif name in ("right", "top"):
            layout[name] = round(1.0 - (1.0 - fraction) * scale, 6)
        else:
            raise TypeError(f"scaled_layout() got an unknown layout value {name!r}")
    return layout


class Blitter(Protocol):
    """Fast rasterisation of one figure whose changing artists are marked animated."""

    def blit(self, canvas: FigureCanvasAgg) -> None:
        """Leave the finished image in ``canvas``'s buffer."""

    def set_animated(self, animated: bool) -> None:
        """Mark the changing artists animated (skipped by a full draw) or not."""


_STATE_ATTRIBUTE = "_robot_lab_state"
_TEXT_SCALE = "text_scale"


def figure_state(figure: Figure) -> dict[str, Any]:
    """A dict kept on the figure itself, for what a plot builds once per figure (its artists,
    its blitter).

    Not a module-level ``WeakKeyDictionary`` keyed by the figure: its values (artists, axes)
    reference the figure, so such a cache keeps every figure alive forever — one leaked figure
    and background per download. On the figure, the two go together. ``figure.clear()`` keeps
    the dict: a cache must check that its axes are still the figure's.
    """
    state: dict[str, Any] | None = figure.__dict__.get(_STATE_ATTRIBUTE)
    if state is None:
        state = {}
        setattr(figure, _STATE_ATTRIBUTE, state)
    return state


def _blitter_of(figure: Figure) -> Blitter | None:
    blitter: Blitter | None = figure_state(figure).get("blitter")
    return blitter


def register_blitter(figure: Figure, blitter: Blitter | None) -> None:
    """Use ``blitter`` to rasterise ``figure`` from now on (None: back to full draws)."""
    if blitter is None:
        figure_state(figure).pop("blitter", None)
    else:
        figure_state(figure)["blitter"] = blitter


def _canvas(figure: Figure) -> FigureCanvasAgg:
    canvas = figure.canvas
    if not isinstance(canvas, FigureCanvasAgg):
        canvas = TextCachingCanvasAgg(figure)
    return canvas


def figure_to_rgb(figure: Figure) -> np.ndarray:
    """Rasterise to an (H, W, 3) uint8 array."""
    canvas = _canvas(figure)
    blitter = _blitter_of(figure)
    if blitter is None:
        canvas.draw()
    else:
        blitter.blit(canvas)
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def figure_to_png(figure: Figure) -> bytes:
    """Encode as PNG bytes."""
    buffer = io.BytesIO()
    with all_artists_drawn(figure):
        _canvas(figure).print_png(buffer)
    return buffer.getvalue()


def save_figure(figure: Figure, path: str) -> None:
    """Write the figure to a file; the format follows the extension (``.png``, ``.svg``, ``.pdf``)."""
    with all_artists_drawn(figure):
        figure.savefig(path)


class all_artists_drawn:
    """A full draw (save, export) skips animated artists: un-mark them for its duration."""

    def __init__(self, figure: Figure) -> None:
        self._blitter = _blitter_of(figure)

    def __enter__(self) -> None:
        if self._blitter is not None:
            self._blitter.set_animated(False)

    def __exit__(self, *exc: object) -> None:
        if self._blitter is not None:
            self._blitter.set_animated(True)


class BlittedFigure:
    """A :class:`Blitter` for any figure built once and then updated in place.

    The artists a new run changes (lines, texts, patches) are listed at construction and marked
    animated; everything else — axes, ticks, labels, legends, grid — is the background,
    rasterised by a full draw once per *view* and then restored from a copy. The view is any
    hashable value the caller sets to what shapes the background (typically every axis' limits,
    rounded out so most slider changes keep them, and any static text): a new view redraws the
    background once.

    Usage (a report's ``draw``, called with the same figure again and again)::

        blitted = BlittedFigure(figure, changing=[line, text, ...])   # once, after building
        register_blitter(figure, blitted)
        ...                                                            # each run:
        line.set_data(t, q); axes.set_ylim(low, high)
        blitted.view = (low, high)
        figure_to_rgb(figure)                                          # blits

    A full draw for a file (:func:`figure_to_png`, :func:`save_figure`) draws everything.

    Args:
        figure: The figure (its layout engine should be None: a fixed layout, so the
            background's geometry does not depend on the changing texts).
        changing: The artists drawn over the background on every rasterisation, in order.
    """

    def __init__(self, figure: Figure, changing: Sequence[Artist]) -> None:
        self.figure = figure
        self.changing = list(changing)
        self.view: Hashable = ()
        self._background: Any = None
        self._background_view: Hashable | None = None
        self.set_animated(True)

    def set_animated(self, animated: bool) -> None:
        for artist in self.changing:
            artist.set_animated(animated)
        self._background = None

    def blit(self, canvas: FigureCanvasAgg) -> None:
        """Restore the background if the view is unchanged, else redraw and copy it; then draw
        the changing artists over it."""
        if self._background is None or self._background_view != self.view:
            canvas.draw()  # animated artists are skipped: this is the background
            self._background = canvas.copy_from_bbox(self.figure.bbox)
            self._background_view = self.view
        else:
            canvas.restore_region(self._background)
        draw_changing(self.changing, canvas)


def draw_changing(artists: Sequence[Artist], canvas: FigureCanvasAgg) -> None:
    """Draw a blitter's changing ``artists`` over the restored background, in order."""
    renderer = canvas.get_renderer()
    for artist in artists:
        if not artist.get_visible():
            continue
        if artist.axes is not None:
            artist.axes.draw_artist(artist)
        else:
            artist.draw(renderer)  # a figure-level artist (a suptitle, a figure text)
