"""The pole map: open-loop, closed-loop and observer poles in the s-plane, on a ζ / ωn grid.

A pole ``s = −ζ ωn ± j ωn √(1 − ζ²)`` sits at distance ωn from the origin, on the ray at angle
``arccos ζ`` from the negative real axis. So the grid's circles are lines of constant natural
frequency (speed) and its rays lines of constant damping (overshoot); the right half-plane,
shaded, is unstable. Drawn on a given Figure, never through pyplot.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from numpy.typing import ArrayLike

#: How each pole set is drawn: label, marker, colour, filled.
_STYLES = {
    "open loop": ("x", "#d62728", True),
    "closed loop": ("o", "#1f77b4", True),
    "observer": ("s", "#2ca02c", False),
}
GRID_COLOR = "0.8"
DEFAULT_ZETAS = (0.2, 0.4, 0.6, 0.8)


class HasPoles(Protocol):
    """Anything with a ``poles()`` method, e.g. a ``control.StateSpace`` or ``TransferFunction``."""

    def poles(self) -> np.ndarray: ...


Poles = ArrayLike | HasPoles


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
    poles = {name: _as_poles(value) for name, value in sets.items() if value is not None}
    every = np.concatenate(list(poles.values()))
    radius = _extent(every)
    right = max(0.45 * radius, 1.25 * float(every.real.max()))
    _draw_grid(axes, radius, right, zetas, wns_rad_s)
    for name, values in poles.items():
        _draw_poles(axes, name, values)
    axes.set_xlabel("Re s [rad/s]")
    axes.set_ylabel("Im s [rad/s]")
    axes.set_title(title)
    # Outside the data area: the grid labels and poles stay readable.
    axes.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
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


def _draw_grid(
    axes: Axes, radius: float, right: float, zetas: Sequence[float], wns: Sequence[float] | None
) -> None:
    """Axes, the shaded unstable half-plane, ζ rays and ωn half-circles, each labelled."""
    axes.axhline(0.0, color="0.5", linewidth=0.8, zorder=1)
    axes.axvline(0.0, color="0.5", linewidth=0.8, zorder=1)
    axes.axvspan(0.0, right, color="#d62728", alpha=0.06, linewidth=0, zorder=0)
    axes.text(0.5 * right, -0.92 * radius, "unstable", color="#d62728", ha="center", fontsize=8)
    for zeta in zetas:
        end = radius * np.array([-zeta, np.sqrt(1.0 - zeta**2)])
        for sign in (1.0, -1.0):
            axes.plot([0.0, end[0]], [0.0, sign * end[1]], color=GRID_COLOR, lw=0.8, zorder=1)
        # The number alone, centred on its ray: "ζ = …" labels overlap where rays bunch up.
        axes.text(
            0.9 * end[0],
            0.9 * end[1],
            f"{zeta:g}",
            color="0.4",
            fontsize=7,
            ha="center",
            va="center",
            bbox=_LABEL_BOX,
        )
    if wns is None:
        wns = [w for w in MaxNLocator(4).tick_values(0.0, radius) if 0 < w < radius]
    angle = np.linspace(np.pi / 2, 3 * np.pi / 2, 91)
    for wn in wns:
        axes.plot(wn * np.cos(angle), wn * np.sin(angle), color=GRID_COLOR, lw=0.8, zorder=1)
        # The number alone, just under the real axis where the circle crosses it.
        axes.text(
            -wn,
            -0.03 * radius,
            f"{wn:g}",
            color="0.4",
            fontsize=7,
            ha="center",
            va="top",
            bbox=_LABEL_BOX,
        )
    axes.text(
        1.02,
        0.0,
        "grid: ζ rays,\nωn circles [rad/s]",
        transform=axes.transAxes,
        color="0.4",
        fontsize=7,
        va="bottom",
    )
    axes.set_xlim(-radius, right)
    axes.set_ylim(-radius, radius)
    axes.set_aspect("equal", adjustable="box")


def _draw_poles(axes: Axes, name: str, poles: np.ndarray) -> None:
    marker, color, filled = _STYLES[name]
    axes.plot(
        poles.real,
        poles.imag,
        linestyle="none",
        marker=marker,
        markersize=9,
        markeredgewidth=2,
        color=color,
        markerfacecolor=color if filled else "none",
        label=f"{name} ({poles.size})",
        zorder=3,
    )
