"""Figures without pyplot: create, rasterise and encode on the Agg canvas.

pyplot keeps a process-global figure registry that is unsafe from server threads; a
:class:`matplotlib.figure.Figure` with its own Agg canvas is not.

A plot on the interactive path can register a :class:`Blitter` for its figure: its static part
(axes, ticks, labels, legends) is then rasterised once and restored from a copy, and only the
artists that change are drawn again — 7–10 ms instead of ~70 ms.
"""

from __future__ import annotations

import io
import weakref
from typing import Protocol

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

#: Report figure size [inches] and resolution [dpi]: 800 × 500 px.
REPORT_SIZE_IN = (8.0, 5.0)
REPORT_DPI = 100


def new_figure(size_in: tuple[float, float] = REPORT_SIZE_IN, dpi: int = REPORT_DPI) -> Figure:
    """A blank figure attached to its own Agg canvas."""
    figure = Figure(figsize=size_in, dpi=dpi, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


class Blitter(Protocol):
    """Fast rasterisation of one figure whose changing artists are marked animated."""

    def blit(self, canvas: FigureCanvasAgg) -> None:
        """Leave the finished image in ``canvas``'s buffer."""

    def set_animated(self, animated: bool) -> None:
        """Mark the changing artists animated (skipped by a full draw) or not."""


_BLITTERS: weakref.WeakKeyDictionary[Figure, Blitter] = weakref.WeakKeyDictionary()


def register_blitter(figure: Figure, blitter: Blitter | None) -> None:
    """Use ``blitter`` to rasterise ``figure`` from now on (None: back to full draws)."""
    if blitter is None:
        _BLITTERS.pop(figure, None)
    else:
        _BLITTERS[figure] = blitter


def _canvas(figure: Figure) -> FigureCanvasAgg:
    canvas = figure.canvas
    if not isinstance(canvas, FigureCanvasAgg):
        canvas = FigureCanvasAgg(figure)
    return canvas


def figure_to_rgb(figure: Figure) -> np.ndarray:
    """Rasterise to an (H, W, 3) uint8 array."""
    canvas = _canvas(figure)
    blitter = _BLITTERS.get(figure)
    if blitter is None:
        canvas.draw()
    else:
        blitter.blit(canvas)
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def figure_to_png(figure: Figure) -> bytes:
    """Encode as PNG bytes."""
    buffer = io.BytesIO()
    with _all_artists_drawn(figure):
        _canvas(figure).print_png(buffer)
    return buffer.getvalue()


def save_figure(figure: Figure, path: str) -> None:
    """Write the figure to a file; the format follows the extension (``.png``, ``.svg``, ``.pdf``)."""
    with _all_artists_drawn(figure):
        figure.savefig(path)


class _all_artists_drawn:
    """A full draw (save, export) skips animated artists: un-mark them for its duration."""

    def __init__(self, figure: Figure) -> None:
        self._blitter = _BLITTERS.get(figure)

    def __enter__(self) -> None:
        if self._blitter is not None:
            self._blitter.set_animated(False)

    def __exit__(self, *exc: object) -> None:
        if self._blitter is not None:
            self._blitter.set_animated(True)
