"""The pole map: open-loop, closed-loop and observer poles in the s-plane, on a ζ / ωn grid.

A pole ``s = −ζ ωn ± j ωn √(1 − ζ²)`` sits at distance ωn from the origin, on the ray at angle
``arccos ζ`` from the negative real axis. So the grid's circles are lines of constant natural
frequency (speed) and its rays lines of constant damping (overshoot); the right half-plane,
shaded, is unstable. Drawn on a given Figure or Axes, never through pyplot.

A report on the slider-to-plot path keeps a :class:`PoleMap` and only updates it: the pole
markers move (they are the changing artists of a blitted figure), while the grid, the limits
and the legend — the background — are drawn again only when the view changes. The view's
extent is rounded out (:func:`nice_ceil`), so most slider changes keep it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Hashable, Mapping, Sequence
from typing import Any, Literal, Protocol

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backend_bases import RendererBase
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.ticker import MaxNLocator
from numpy.typing import ArrayLike

#: How each pole set is drawn: label, marker, colour, filled.
_STYLES = {
    "open loop": ("x", "#d62728", True),
    "closed loop": ("o", "#1f77b4", True),
    "observer": ("s", "#2ca02c", False),
}
POLE_SETS = tuple(_STYLES)
GRID_COLOR = "0.8"
DEFAULT_ZETAS = (0.2, 0.4, 0.6, 0.8)
#: Mantissas a rounded-out extent takes (each at most a third above the one before).
NICE_MANTISSAS = (1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)


class HasPoles(Protocol):
    """Anything with a ``poles()`` method, e.g. a ``control.StateSpace`` or ``TransferFunction``."""

    def poles(self) -> np.ndarray: ...


Poles = ArrayLike | HasPoles


def nice_ceil(value: float) -> float:
    """The smallest of 1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8 × 10^k that is ≥ ``value`` (> 0).

    A view sized by it stays the same while the data grows by up to a third: most slider
    changes keep a blitted background.
    """
    if not math.isfinite(value) or value <= 0:
        return 1.0
    decade = 10.0 ** math.floor(math.log10(value))
    for mantissa in NICE_MANTISSAS:
        if mantissa * decade >= value * (1 - 1e-12):
            return mantissa * decade
    return 10.0 * decade


def rounded_out(low: float, high: float, step_fraction: float = 0.1) -> tuple[float, float]:
    """(low, high) out to multiples of ``step_fraction`` of the span rounded up by
    :func:`nice_ceil`: most slider changes keep such a view (and a blitted background)."""
    step = step_fraction * nice_ceil(high - low)
    return step * math.floor(low / step), step * math.ceil(high / step)


def rounded_view(
    values: ArrayLike, pad_fraction: float = 0.04, min_span: float = 0.0
) -> tuple[float, float]:
    """The finite values' range (at least ``min_span`` wide, about its middle) padded by
    ``pad_fraction`` of it, then :func:`rounded_out`."""
    array = np.asarray(values, dtype=float)
    finite = array[np.isfinite(array)]
    if finite.size == 0:
        return (-0.5 * min_span, 0.5 * min_span) if min_span > 0 else (-1.0, 1.0)
    low, high = float(finite.min()), float(finite.max())
    if high - low < min_span:
        middle = 0.5 * (low + high)
        low, high = middle - 0.5 * min_span, middle + 0.5 * min_span
    pad = pad_fraction * (high - low) + 1e-3 * max(1.0, abs(high), abs(low))
    return rounded_out(low - pad, high + pad)


class PoleMap:
    """Pole sets on one s-plane axes with a ζ / ωn grid, built once and updated in place.

    Args:
        axes: Drawn on (its limits, aspect and grid belong to the map).
        names: The pole sets shown, each one of :data:`POLE_SETS`; one marker line each.
        zetas: Damping ratios of the constant-ζ rays, each in (0, 1).
        circles: The constant-ωn circles, when none are given, are round values inside the
            extent, as ``MaxNLocator(circles)`` ticks it (3: two circles, 4: three or four).

    Attributes:
        lines: Each pole set's ``Line2D`` (one marker per pole), by name.
        view: What the background shows (extent, circles, labels): changes only with it.
    """

    def __init__(
        self,
        axes: Axes,
        names: Sequence[str] = POLE_SETS,
        *,
        zetas: Sequence[float] = DEFAULT_ZETAS,
        circles: int = 4,
    ) -> None:
        self.axes = axes
        self.zetas = tuple(zetas)
        self.circles = circles
        self.lines = {name: _pole_line(axes, name) for name in names}
        self.view: Hashable = ()
        self._grid: list[Artist] = []
        self._grid_key: Hashable = None
        self._legend_kwargs: dict[str, Any] | None = None
        axes.set_aspect("equal", adjustable="box")

    @property
    def changing(self) -> list[Artist]:
        """The artists a new design moves: the pole markers."""
        return list(self.lines.values())

    def legend(self, **kwargs: Any) -> None:
        """A legend of every labelled line of the axes (kept up to date by :meth:`update`)."""
        self._legend_kwargs = kwargs
        self.axes.legend(**kwargs)

    def update(
        self,
        poles: Mapping[str, Poles],
        *,
        wns_rad_s: Sequence[float] | None = None,
        extent_of: Sequence[str] | None = None,
    ) -> None:
        """Show new poles; redraw the grid only if the rounded-out extent changes.

        Args:
            poles: Poles [rad/s] per set name (complex array-like, or a system with ``poles()``).
            wns_rad_s: Radii of the constant-ωn circles [rad/s]; default: round values inside.
            extent_of: The sets the extent is taken from (default: all).
        """
        values = {name: _as_poles(poles[name]) for name in self.lines}
        for name, line in self.lines.items():
            line.set_data(values[name].real, values[name].imag)
            line.set_label(f"{name} ({values[name].size})")
        shown = [values[name] for name in (extent_of or values)]
        every = np.concatenate(shown) if shown else np.zeros(0, dtype=complex)
        radius = nice_ceil(_extent(every))
        rightmost = float(every.real.max()) if every.size else 0.0
        right = max(0.45 * radius, nice_ceil(1.25 * rightmost) if rightmost > 0 else 0.0)
        if wns_rad_s is None:
            ticks = MaxNLocator(self.circles).tick_values(0.0, radius)
            wns_rad_s = [float(w) for w in ticks if 0 < w < radius]
        grid_key = (radius, right, tuple(wns_rad_s), self.zetas)
        if grid_key != self._grid_key:
            for artist in self._grid:
                artist.remove()
            self._grid = _draw_grid(self.axes, radius, right, self.zetas, wns_rad_s)
            self._grid_key = grid_key
        labels = tuple(str(line.get_label()) for line in self.lines.values())
        legend = self.axes.get_legend()
        if self._legend_kwargs is not None and (
            legend is None
            or tuple(t.get_text() for t in legend.get_texts())[: len(labels)] != labels
        ):
            self.axes.legend(**self._legend_kwargs)
        self.view = (grid_key, labels)


def _pole_line(axes: Axes, name: str) -> Line2D:
    marker, color, filled = _STYLES[name]
    (line,) = axes.plot(
        [],
        [],
        linestyle="none",
        marker=marker,
        markersize=9,
        markeredgewidth=2,
        color=color,
        markerfacecolor=color if filled else "none",
        label=name,
        zorder=3,
    )
    return line


def draw_pole_map(
    figure: Figure,
    open_loop: Poles,
    closed_loop: Poles,
    observer: Poles | None = None,
    *,
    zetas: Sequence[float] = DEFAULT_ZETAS,
    wns_rad_s: Sequence[float] | None = None,
    title: str = "Poles in the s-plane",
) -> Axes:
    """Clear ``figure`` and draw the pole sets on one s-plane with a ζ / ωn grid.

    Args:
        figure: The figure to draw on (cleared first).
        open_loop: Poles of the plant [rad/s] (complex array-like, or a system with ``poles()``).
        closed_loop: Poles of the controlled loop [rad/s].
        observer: Poles of the observer error dynamics [rad/s], if any.
        zetas: Damping ratios of the constant-ζ rays, each in (0, 1).
        wns_rad_s: Radii of the constant-ωn circles [rad/s]; default: round values up to the
            largest pole.
        title: Axes title.

    Returns:
        The axes drawn on; each pole set is one ``Line2D`` with one marker per pole.
    """
    figure.clear()
    axes = figure.add_subplot()
    sets = {"open loop": open_loop, "closed loop": closed_loop, "observer": observer}
    poles = {name: value for name, value in sets.items() if value is not None}
    pole_map = PoleMap(axes, tuple(poles), zetas=zetas)
    pole_map.update(poles, wns_rad_s=wns_rad_s)
    axes.set_xlabel("Re s [rad/s]")
    axes.set_ylabel("Im s [rad/s]")
    axes.set_title(title)
    # Outside the data area: the grid labels and poles stay readable.
    pole_map.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    return axes


def _as_poles(value: Poles) -> np.ndarray:
    if hasattr(value, "poles"):
        value = value.poles()
    return np.atleast_1d(np.asarray(value, dtype=complex))


def _extent(poles: np.ndarray) -> float:
    """Half-width of the view [rad/s]: 25 % beyond the farthest pole."""
    farthest = float(np.abs(poles).max()) if poles.size else 0.0
    return 1.25 * farthest if farthest > 0 else 1.0


#: Grid labels sit on a white patch so the lines under them do not cross the digits.
_LABEL_BOX = {"boxstyle": "square,pad=0.1", "facecolor": "white", "edgecolor": "none", "alpha": 0.8}
#: Grid labels go over the grid lines (1) and a locus (2), under the pole markers (3).
_LABEL_ZORDER = 2.5
#: The ζ labels sit this far out along their rays [fraction of the view's half-height]; one
#: that would run into its neighbour goes in to the second radius.
_ZETA_LABEL_RADIUS, _STAGGERED_LABEL_RADIUS = 0.9, 0.72
#: The ωn labels' distance from the real axis [fraction of the view's half-height].
_WN_LABEL_OFFSET = 0.03
#: Two grid labels closer than this [em of their font] are crowded (about a space's width).
_LABEL_GAP_EM = 0.3
#: The "unstable" label's inset from the axes' right edge [fraction of the axes width].
_EDGE_INSET = 0.015


def _draw_grid(
    axes: Axes, radius: float, right: float, zetas: Sequence[float], wns: Sequence[float]
) -> list[Artist]:
    """Axes, the shaded unstable half-plane, ζ rays and ωn half-circles, each labelled; the
    view set to them. Returns the artists drawn."""
    drawn: list[Artist] = [
        axes.axhline(0.0, color="0.5", linewidth=0.8, zorder=1),
        axes.axvline(0.0, color="0.5", linewidth=0.8, zorder=1),
        axes.axvspan(0.0, right, color="#d62728", alpha=0.06, linewidth=0, zorder=0),
        # Against the axes' right edge, not centred in the strip: a narrow strip (or larger
        # text) would push a centred label out over the grid note beside the axes.
        axes.text(
            1.0 - _EDGE_INSET,
            0.04,
            "unstable",
            transform=axes.transAxes,
            color="#d62728",
            ha="right",
            fontsize=8,
            zorder=_LABEL_ZORDER,
        ),
    ]
    zeta_labels: list[_Movable] = []
    for zeta in sorted(zetas):
        end = radius * np.array([-zeta, np.sqrt(1.0 - zeta**2)])
        for sign in (1.0, -1.0):
            drawn += axes.plot(
                [0.0, end[0]], [0.0, sign * end[1]], color=GRID_COLOR, lw=0.8, zorder=1
            )
        # The number alone, centred on its ray: "ζ = …" labels overlap where rays bunch up.
        label = _grid_label(axes, _ZETA_LABEL_RADIUS * end, f"{zeta:g}", "center")
        drawn.append(label)
        # Crowded: further in along the ray, so the two neighbours sit at different heights.
        inner = _STAGGERED_LABEL_RADIUS * end
        zeta_labels.append((label, (float(inner[0]), float(inner[1])), "center"))
    angle = np.linspace(np.pi / 2, 3 * np.pi / 2, 91)
    wn_labels: list[_Movable] = []
    for wn in sorted(wns):
        drawn += axes.plot(
            wn * np.cos(angle), wn * np.sin(angle), color=GRID_COLOR, lw=0.8, zorder=1
        )
        # The number alone, just under the real axis where the circle crosses it.
        label = _grid_label(axes, (-wn, -_WN_LABEL_OFFSET * radius), f"{wn:g}", "top")
        drawn.append(label)
        # Crowded: just above the axis instead.
        wn_labels.append((label, (-wn, _WN_LABEL_OFFSET * radius), "bottom"))
    drawn.append(
        axes.text(
            1.02,
            0.0,
            "grid: ζ rays,\nωn circles [rad/s]",
            transform=axes.transAxes,
            color="0.4",
            fontsize=7,
            va="bottom",
        )
    )
    axes.set_xlim(-radius, right)
    axes.set_ylim(-radius, radius)
    _stagger_crowded(axes, zeta_labels)
    _stagger_crowded(axes, wn_labels)
    return drawn


#: A grid label, where it goes [rad/s] if it runs into its neighbour, and its alignment there.
_Movable = tuple[Text, tuple[float, float], Literal["bottom", "center"]]


def _grid_label(axes: Axes, at: ArrayLike, text: str, va: Literal["center", "top"]) -> Text:
    """A grid line's number (a ζ ray's, an ωn circle's) at ``at`` (data coordinates), boxed."""
    x, y = (float(v) for v in np.asarray(at, dtype=float))
    return axes.text(x, y, text, color="0.4", fontsize=7, ha="center", va=va, bbox=_LABEL_BOX,
                     zorder=_LABEL_ZORDER)  # fmt: skip


def _stagger_crowded(axes: Axes, labels: Sequence[_Movable]) -> None:
    """Move each label that runs into the one before it (and that one stayed) to its second
    place: neighbouring rays at small ζ steps, or circles at small ωn steps, bunch their labels
    up on a small map or with large text. Nothing moves where the labels fit.

    ``labels``: in order along their row (increasing ζ, increasing ωn).
    """
    figure = axes.get_figure(root=True)
    renderer = _renderer_of(figure)
    if figure is None or renderer is None or len(labels) < 2:
        return
    axes.apply_aspect()  # the equal aspect's box: the labels' positions in pixels
    previous_moved = False
    for (previous, _, _), (label, second_place, va) in itertools.pairwise(labels):
        moved = not previous_moved and _overlap(previous, label, renderer, figure.dpi)
        if moved:
            label.set_position(second_place)
            label.set_verticalalignment(va)
        previous_moved = moved


def _overlap(first: Text, second: Text, renderer: RendererBase, dpi: float) -> bool:
    """Closer than :data:`_LABEL_GAP_EM`: "100" and "50" side by side read as "10050"."""
    a, b = first.get_window_extent(renderer), second.get_window_extent(renderer)
    margin = _LABEL_GAP_EM * float(second.get_fontsize()) * dpi / 72.0
    return (
        a.x0 - margin < b.x1
        and b.x0 - margin < a.x1
        and a.y0 - margin < b.y1
        and b.y0 - margin < a.y1
    )


def _renderer_of(figure: Figure | None) -> RendererBase | None:
    if figure is None:
        return None
    get_renderer = getattr(figure.canvas, "get_renderer", None)
    return get_renderer() if callable(get_renderer) else None
