"""An Agg canvas that rasterises each text once and pastes its glyphs on every later draw.

A report's full draw (axes, ticks, labels, legends; every background of a blitted report) is
mostly text: of a four-panel report's ~120 ms, laying out and rendering the glyphs of its ~250
strings takes about half, and nearly every string is the same, at the same place, as in the
draw before (tick labels, axis labels, legends, titles of a view that moved one axis).
:class:`TextCachingRendererAgg` records the glyph images FreeType makes for a string (the
``draw_text_image`` calls Agg's ``draw_text`` ends in) and replays them when the same string is
drawn again with the same font, size, angle, antialiasing and position (to the exact float:
Agg places glyphs at sub-pixel offsets). The pixels are the same as without it
(``tests/test_text_cache.py``); the colour comes from the graphics context of each draw, so one
recording serves any colour.

It also answers ``Text._get_layout``'s question for a font's line metrics once per font and
size (matplotlib otherwise finds the font and reads its tables for every text it lays out).

Measured on this machine (a full draw of each report, plain Agg canvas / this one, median of 9,
in one process): lqr 179 / 68 ms, pole placement 179 / 71, pid_terms 90 / 37, computed torque
122 / 40, mrac 202 / 96; all pixel-identical.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg, get_hinting_flag
from matplotlib.font_manager import fontManager, get_font

#: Recorded strings kept per renderer; past it the cache starts afresh. A report's ~150-300
#: strings hold ~1 kB each with their keys (measured), so this is ~2 MB a figure at most, the
#: strings of some ten views.
MAX_CACHED_TEXTS = 2000

_GlyphImages = list[tuple[np.ndarray, int, int, float]]


class _Recorder:
    """Stands in for the C++ Agg renderer during one ``draw_text``: forwards its glyph images
    and keeps a copy of each; any other call makes the recording unusable."""

    def __init__(self, renderer: Any) -> None:
        self.renderer = renderer
        self.images: _GlyphImages = []
        self.complete = True

    def draw_text_image(self, image: Any, x: int, y: int, angle: float, gc: Any) -> None:
        image = np.array(image, copy=True)  # FreeType reuses its buffer for the next glyph
        self.images.append((image, x, y, angle))
        self.renderer.draw_text_image(image, x, y, angle, gc)

    def __getattr__(self, name: str) -> Any:
        self.complete = False  # e.g. draw_path for a box: not replayed, so never cached
        return getattr(self.renderer, name)


class TextCachingRendererAgg(RendererAgg):
    """A :class:`~matplotlib.backends.backend_agg.RendererAgg` whose plain (non-math) texts are
    rasterised once per string, font, angle and position, and pasted afterwards."""

    def __init__(self, width: float, height: float, dpi: float) -> None:
        super().__init__(width, height, dpi)
        self._texts: dict[Any, _GlyphImages | None] = {}
        self._font_heights: dict[Any, tuple[float | None, float | None, float | None]] = {}

    def _get_font_height_metrics(self, prop: Any) -> tuple[float | None, ...]:
        """(ascent, descent, line gap) [px] of ``prop``'s font, once per font and size.

        ``Text._get_layout`` asks a renderer for these first (matplotlib ≥ 3.10) and otherwise
        finds the font and reads two of its tables on every layout of every text: ~15 % of a
        full draw. The same numbers, worked out as it does (OS/2 table, else hhea).
        """
        key = tuple(prop.__dict__.items())
        metrics = self._font_heights.get(key)
        if metrics is None:
            metrics = self._font_heights[key] = _font_height_metrics(prop, self.dpi)
        return metrics

    def draw_text(  # type: ignore[override]
        self,
        gc: Any,
        x: float,
        y: float,
        s: str,
        prop: Any,
        angle: float,
        ismath: Any = False,
        mtext: Any = None,
    ) -> None:
        key = None if ismath else _text_key(x, y, s, prop, angle, gc, mtext)
        if key is None:
            super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)
            return
        images = self._texts.get(key)
        if images is not None:
            draw = self._renderer.draw_text_image
            for image, image_x, image_y, image_angle in images:
                draw(image, image_x, image_y, image_angle, gc)
            return
        renderer = self._renderer
        recorder = self._renderer = _Recorder(renderer)
        try:
            super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)
        finally:
            self._renderer = renderer
        if recorder.complete and key not in self._texts:
            if len(self._texts) >= MAX_CACHED_TEXTS:
                self._texts.clear()
            self._texts[key] = recorder.images


def _font_height_metrics(prop: Any, dpi: float) -> tuple[float | None, float | None, float | None]:
    font: Any = get_font(fontManager._find_fonts_by_props(prop))  # its tables are typed per name
    for table_name, line_gap_key, ascent_key, descent_key in (
        ("OS/2", "sTypoLineGap", "sTypoAscender", "sTypoDescender"),
        ("hhea", "lineGap", "ascent", "descent"),
    ):
        table = font.get_sfnt_table(table_name)
        if table is None:
            continue
        scale = 1 / font.get_sfnt_table("head")["unitsPerEm"] * prop.get_size_in_points() * dpi / 72
        return table[ascent_key] * scale, -table[descent_key] * scale, table[line_gap_key] * scale
    return None, None, None  # matplotlib then measures "lp" itself


def _text_key(
    x: float, y: float, s: str, prop: Any, angle: float, gc: Any, mtext: Any
) -> tuple[Any, ...] | None:
    """What a string's glyph images depend on, or None if some of it cannot be a key."""
    features = language = None
    if mtext is not None:
        features = mtext.get_fontfeatures() if hasattr(mtext, "get_fontfeatures") else None
        language = mtext.get_language() if hasattr(mtext, "get_language") else None
    key = (
        s,
        tuple(prop.__dict__.items()),  # family, style, weight, size, file …: what a font is
        float(x),
        float(y),
        float(angle),
        bool(gc.get_antialiased()),
        get_hinting_flag(),
        features,
        language,
    )
    try:
        hash(key)
    except TypeError:  # e.g. features given as a list
        return None
    return key


class TextCachingCanvasAgg(FigureCanvasAgg):
    """A :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg` drawing with a
    :class:`TextCachingRendererAgg` (one per canvas size and dpi, as Agg keeps its renderer)."""

    def get_renderer(self) -> RendererAgg:
        width, height = self.get_width_height(physical=True)
        key = width, height, self.figure.dpi
        if self._lastKey != key:
            self.renderer = TextCachingRendererAgg(width, height, self.figure.dpi)
            self._lastKey = key  # type: ignore[assignment]  # stubs type it None
        return self.renderer
