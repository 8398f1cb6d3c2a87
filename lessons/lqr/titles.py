"""The LQR reports' titles on as many lines as their room takes: measured in the figure's own
pixels, so a larger text scale (:func:`lab.plots.render.new_figure`) wraps them sooner.

A title's numbers change with every run, so it is wrapped on every draw: a line's width is the
sum of its characters' advances, each looked up in the font once.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable, Sequence

from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties, findfont, get_font

#: The reports' titles' font size [pt].
TITLE_FONT_PT = 8.0

#: Whether a line fits its room.
Fits = Callable[[str], bool]

#: Holds a number to its unit while a title is wrapped ("0.63 s" is not split).
_KEEP = "\u00a0"


def text_width_px(figure: Figure, text: str, size_pt: float | str = TITLE_FONT_PT) -> float:
    """About how wide ``text`` is drawn on ``figure`` at ``size_pt`` [pt, or a size name] [px]:
    its characters' advances, a little generous (kerning aside, within a percent)."""
    points = FontProperties(size=size_pt).get_size_in_points()
    advances = sum(_advance_px(character, points, figure.dpi) for character in text)
    return _GENEROUS * advances


#: How much wider than the sum of its characters' advances a text is taken to be.
_GENEROUS = 1.01


@functools.lru_cache(maxsize=4096)
def _advance_px(character: str, size_pt: float, dpi: float) -> float:
    """A character's advance in the default font [px]: measured once, a text's width is then
    a sum (laying out every candidate line would take about a millisecond each)."""
    font = get_font(findfont(FontProperties(size=size_pt)))
    font.set_size(size_pt, dpi)  # the font object is shared: a renderer sets its size too
    return float(font.load_char(ord(character)).linearHoriAdvance) / 65536.0


def fits_in(figure: Figure, width_px: float) -> Fits:
    """A title line of at most ``width_px`` [px] on ``figure`` fits."""
    return lambda line: text_width_px(figure, line.replace(_KEEP, " ")) <= width_px


def wrapped(text: str, fits: Fits, then: str = "", joiner: str = " · ") -> str:
    """``text`` on as few lines that ``fits`` as it takes, then ``then`` after ``joiner`` on the
    last line if that still fits, else on a line of its own.

    Lines break after a comma where that takes no more lines than breaking between any two
    words; a number stays with its unit. A word too long for a line keeps a line to itself.
    """
    kept = re.sub(r"(?<=\d) ", _KEEP, text)
    words = kept.split(" ")
    by_clauses: list[str] = []
    for clause in re.split(r"(?<=,) ", kept):
        if by_clauses and fits(f"{by_clauses[-1]} {clause}"):
            by_clauses[-1] += f" {clause}"
        else:
            by_clauses += _packed([], clause.split(" "), fits)
    candidates = []
    for lines in (by_clauses, _packed([], words, fits)):
        lines = list(lines) or [""]
        if then and fits(lines[-1] + joiner + then):
            lines[-1] += joiner + then
        elif then:
            lines.append(then)
        candidates.append(lines)
    fewest = min(candidates, key=len)  # the first (by clauses) of equally many
    return "\n".join(fewest).replace(_KEEP, " ")


def _packed(lines: list[str], words: Sequence[str], fits: Fits) -> list[str]:
    """``lines`` with ``words`` added: onto the last line while it fits, then on new lines."""
    lines = list(lines)
    for word in words:
        if lines and fits(f"{lines[-1]} {word}"):
            lines[-1] += f" {word}"
        else:
            lines.append(word)
    return lines
