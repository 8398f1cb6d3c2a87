"""The LQR reports' titles on as many lines as their room takes: measured in the figure's own
pixels, so a larger text scale (:func:`lab.plots.render.new_figure`) wraps them sooner.

A title's numbers change with every run, so it is wrapped on every draw; measuring a line is a
font-metrics look-up (no drawing), well under a millisecond.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence

from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties

#: The reports' titles' font size [pt].
TITLE_FONT_PT = 8.0

#: Whether a line fits its room.
Fits = Callable[[str], bool]

#: Holds a number to its unit while a title is wrapped ("0.63 s" is not split).
_KEEP = "\u00a0"


def text_width_px(figure: Figure, text: str, size_pt: float | str = TITLE_FONT_PT) -> float:
    """How wide ``text`` is drawn on ``figure`` at ``size_pt`` [pt, or a size name] [px]."""
    get_renderer = getattr(figure.canvas, "get_renderer", None)
    if not callable(get_renderer):  # not an Agg canvas: about half an em a character
        points = FontProperties(size=size_pt).get_size_in_points()
        return 0.55 * points * figure.dpi / 72.0 * len(text)
    width, _, _ = get_renderer().get_text_width_height_descent(
        text, FontProperties(size=size_pt), ismath=False
    )
    return float(width)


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
