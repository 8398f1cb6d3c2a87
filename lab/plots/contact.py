"""Contact plots: stiffness line over measured points, contact force, tracking, a comparison table.

Each plot is built once on a given :class:`~matplotlib.axes.Axes` (never pyplot), with every
axis labelled with its unit, and then updated in place by ``update`` (new data, limits, texts):
a report redrawn for every slider change reuses its artists and blits only ``changing`` ones
(see :class:`lab.plots.render.BlittedFigure`). ``update`` returns the axes' limits, rounded
out so that most slider changes keep them: the caller's blitting *view*. The ``draw_*``
functions build and update in one call, for a figure drawn once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backend_bases import RendererBase
from matplotlib.legend import Legend
from matplotlib.table import Cell, Table
from matplotlib.text import Text

from lab.plots.render import text_scale

COMMANDED_COLOR = "#1f77b4"
MEASURED_COLOR = "#d62728"
TARGET_COLOR = "#444444"
AXIS_COLORS = ("#1f77b4", "#2ca02c")
_SMALL = 7
#: The room kept between a legend's foot and the curves under it [share of the axes' height].
LEGEND_CLEARANCE = 0.03
#: Mantissas limits are rounded out to (steps of about a tenth of the span; half-spans).
_NICE = (1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)
#: Coarser mantissas for a half-span that scales with a slider (the push's displacement ∝ 1/K_d).
_COARSE = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 7.5, 10.0)

Limits = tuple[float, float, float, float]
LegendLocation = Literal["best", "upper left", "upper right", "lower left", "lower right"]


def nice_ceiling(value: float, mantissas: Sequence[float] = _NICE) -> float:
    """The smallest m·10^k ≥ ``value`` with m among ``mantissas`` (1 for a value ≤ 0 or NaN)."""
    if not (math.isfinite(value) and value > 0):
        return 1.0
    scale = 10.0 ** math.floor(math.log10(value))
    return next((m * scale for m in mantissas if m * scale >= value * (1 - 1e-9)), 10 * scale)


def rounded_out(values: np.ndarray, margin: float = 0.05) -> tuple[float, float]:
    """The finite values' range, widened by ``margin`` of its span on each side and rounded
    out to a step of about a tenth of it: a stable view for nearly the same data."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return 0.0, 1.0
    low, high = float(finite.min()), float(finite.max())
    span = high - low if high > low else max(abs(high), 1.0)
    low, high = low - margin * span, high + margin * span
    step = nice_ceiling((high - low) / 10)
    return step * math.floor(low / step), step * math.ceil(high / step)


def rounded_away_from_zero(values: np.ndarray, margin: float = 0.05) -> tuple[float, float]:
    """Limits that hold 0 and the finite values with ``margin`` of their span, each end rounded
    away from zero to a nice number (a force peak near 26 N keeps 30 N while it moves)."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return 0.0, 1.0
    low, high = min(float(finite.min()), 0.0), max(float(finite.max()), 0.0)
    pad = margin * (high - low if high > low else 1.0)
    return -nice_ceiling(pad - low), nice_ceiling(high + pad)


def padded(values: np.ndarray, margin: float = 0.05) -> tuple[float, float]:
    """The finite values' range widened by ``margin`` of its span on each side (matplotlib's
    own autoscale margin, unrounded: for a time axis, whose samples a slider does not move)."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return 0.0, 1.0
    low, high = float(finite.min()), float(finite.max())
    span = high - low if high > low else max(abs(high), 1.0)
    return low - margin * span, high + margin * span


def _finite_max(values: np.ndarray) -> float:
    """The largest finite value, 0 if none (or all negative)."""
    finite = values[np.isfinite(values)]
    return max(float(finite.max()), 0.0) if finite.size else 0.0


def _height_share(legend: Legend, axes: Axes) -> float:
    """The legend's height as a share of the axes' (0 on a canvas without a renderer)."""
    canvas = axes.get_figure(root=True).canvas  # type: ignore[union-attr]
    get_renderer = getattr(canvas, "get_renderer", None)
    if get_renderer is None:
        return 0.0
    return float(legend.get_window_extent(get_renderer()).height / axes.bbox.height)


def _finite_max_abs(*arrays: np.ndarray) -> float:
    values = np.concatenate([np.abs(np.asarray(a, dtype=float)).ravel() for a in arrays])
    finite = values[np.isfinite(values)]
    return float(finite.max()) if finite.size else 0.0


class OverlaidText(Artist):
    """A text inside a composite artist (a table cell, a legend label) or an axes title, drawn
    on its own over a blitted background.

    Blitting draws a composite whole, and a table's ~30 texts cost ~100 ms (glyphs are rendered
    at every draw). With the text wrapped here the composite (cell frames, static labels) stays
    in the background and only this text is drawn over it: while animated the text is hidden
    from the composite's own draw (the composite still places it), and :meth:`draw` shows it.
    A full draw (``set_animated(False)``) leaves it to the composite again.

    With ``reuse_pixels`` (only for a text over a static background that no other changing
    artist reaches: a table cell, a title outside the data area) the pixels of the last few
    texts shown are kept and pasted back when the same text comes again at the same place.

    Args:
        text: The composite's text (or the axes' title).
        reuse_pixels: Keep the rendered pixels, keyed by the text and its place.
        in_composite: Whether the text is drawn by a composite (False: by its axes).
    """

    #: How many renderings of one text are kept.
    KEPT = 4

    def __init__(
        self, text: Text, *, reuse_pixels: bool = False, in_composite: bool = True
    ) -> None:
        super().__init__()
        self.text = text
        self.reuse_pixels = reuse_pixels
        self.in_composite = in_composite
        self._pixels: dict[tuple[object, ...], object] = {}

    def set_animated(self, b: bool) -> None:
        super().set_animated(b)
        if self.in_composite:  # a composite draws its children whether animated or not
            self.text.set_visible(not b)
        else:  # an axes' own text (a title): skipped by the axes' draw, which still places it
            self.text.set_animated(b)

    def draw(self, renderer: RendererBase) -> None:
        if not self.get_visible() or not self.text.get_text():
            return
        self.text.set_visible(True)  # (a hidden text has no extent)
        try:
            if self.reuse_pixels and hasattr(renderer, "copy_from_bbox"):
                self._draw_or_paste(renderer)
            else:
                self.text.draw(renderer)
        finally:
            self.text.set_visible(not (self.in_composite and self.get_animated()))

    def _draw_or_paste(self, renderer: RendererBase) -> None:
        extent = self.text.get_window_extent(renderer).padded(2)
        key = (self.text.get_text(), *(round(v) for v in extent.bounds))
        pixels = self._pixels.get(key)
        if pixels is not None:
            renderer.restore_region(pixels)  # type: ignore[attr-defined]
            return
        self.text.draw(renderer)
        if len(self._pixels) >= self.KEPT:
            self._pixels.pop(next(iter(self._pixels)))
        self._pixels[key] = renderer.copy_from_bbox(extent)  # type: ignore[attr-defined]


class ForceDisplacementPlot:
    """Measured (displacement, force) points and the line F = K_d·Δx through the origin (and the
    fitted slope, dashed), on ``axes``."""

    def __init__(self, axes: Axes) -> None:
        self.axes = axes
        (self.points,) = axes.plot(
            [], [], ".", color=MEASURED_COLOR, markersize=2.5, alpha=0.5, label="measured"
        )
        (self.design,) = axes.plot([], [], color=COMMANDED_COLOR, linewidth=1.5, label="K_d")
        (self.fit,) = axes.plot([], [], "--", color="k", linewidth=1.0, label="fit")
        axes.axhline(0.0, color="0.7", linewidth=0.6)
        axes.axvline(0.0, color="0.7", linewidth=0.6)
        axes.set_xlabel("displacement Δx [mm]", fontsize=_SMALL)
        axes.set_ylabel("external force [N]", fontsize=_SMALL)
        self.legend = axes.legend(fontsize=_SMALL - 1, frameon=False, loc="upper left")
        # Its labels carry K_d and the fit: drawn over the (static) legend.
        self.labels = [OverlaidText(text) for text in self.legend.get_texts()[1:]]
        self.title = _finish(axes)

    @property
    def changing(self) -> list[Artist]:
        return [self.points, self.design, self.fit, *self.labels, self.title]

    def update(
        self,
        displacement_m: np.ndarray,
        force_n: np.ndarray,
        stiffness_n_m: float,
        *,
        measured_stiffness_n_m: float | None = None,
        title: str = "",
    ) -> Limits:
        """Show these points and slopes; return the limits (x [mm], y [N]).

        Args:
            displacement_m: Tip displacement from the unloaded position [m], shape (N,).
            force_n: External force at each sample [N], shape (N,).
            stiffness_n_m: K_d, the slope of the line drawn [N/m].
            measured_stiffness_n_m: The fitted slope, drawn dashed if given and finite [N/m].
            title: Axes title.
        """
        displacement_mm = 1e3 * np.asarray(displacement_m, dtype=float)
        force = np.asarray(force_n, dtype=float)
        self.points.set_data(displacement_mm, force)
        span = _finite_max_abs(displacement_mm)
        line_mm = np.array([-span, span]) if span > 0 else np.array([-1.0, 1.0])
        self.design.set_data(line_mm, stiffness_n_m * line_mm / 1e3)
        has_fit = measured_stiffness_n_m is not None and math.isfinite(measured_stiffness_n_m)
        fit_n = (measured_stiffness_n_m if has_fit else 0.0) * line_mm / 1e3  # type: ignore[operator]
        self.fit.set_data(line_mm, fit_n)
        self.labels[0].text.set_text(f"K_d = {stiffness_n_m:.0f} N/m")
        self.labels[1].text.set_text(f"fit {measured_stiffness_n_m:.0f} N/m" if has_fit else "")
        self.fit.set_visible(has_fit)
        x_limit = nice_ceiling(1.05 * max(_finite_max_abs(line_mm), 1e-9), _COARSE)
        y_values = [force, self.design.get_ydata()] + ([fit_n] if has_fit else [])
        y_limit = nice_ceiling(1.05 * max(_finite_max_abs(*y_values), 1e-9))  # type: ignore[arg-type]
        self.axes.set_xlim(-x_limit, x_limit)
        self.axes.set_ylim(-y_limit, y_limit)
        self.title.text.set_text(title)
        return (-x_limit, x_limit, -y_limit, y_limit)


class ContactForcePlot:
    """Contact force over time: what the controller asked for and what the wall pushed back."""

    def __init__(self, axes: Axes) -> None:
        self.axes = axes
        (self.commanded,) = axes.plot(
            [], [], color=COMMANDED_COLOR, linewidth=1.0, label="commanded"
        )
        (self.measured,) = axes.plot(
            [], [], color=MEASURED_COLOR, linewidth=1.2, label="measured (F/T)"
        )
        axes.set_xlabel("time [s]", fontsize=_SMALL)
        axes.set_ylabel("force on the wall [N]", fontsize=_SMALL)
        legend = axes.legend(fontsize=_SMALL - 1, frameon=False, loc="upper left")
        #: The share of the axes' height below the legend's foot: the forces are kept under it (a
        #: peak or a chattering force would run through the legend, which grows with the text).
        self.below_legend = 1.0 - _height_share(legend, axes) - LEGEND_CLEARANCE
        self.title = _finish(axes)

    @property
    def changing(self) -> list[Artist]:
        return [self.commanded, self.measured, self.title]

    def update(
        self, t_s: np.ndarray, commanded_n: np.ndarray, measured_n: np.ndarray, *, title: str = ""
    ) -> Limits:
        """Show these forces; return the limits (x [s], y [N]).

        Args:
            t_s: Time [s], shape (N,).
            commanded_n: Commanded force along the surface normal [N], shape (N,).
            measured_n: Measured contact force along the normal [N], shape (N,).
        """
        self.commanded.set_data(t_s, commanded_n)
        self.measured.set_data(t_s, measured_n)
        x_limits = padded(np.asarray(t_s, dtype=float))
        both = np.concatenate([np.asarray(commanded_n, float), np.asarray(measured_n, float)])
        # the largest force, as high as the legend's foot (in limits rounded out from it)
        y_limits = rounded_away_from_zero(np.append(both, _finite_max(both) / self.below_legend))
        self.axes.set_xlim(*x_limits)
        self.axes.set_ylim(*y_limits)
        self.title.text.set_text(title)
        return (*x_limits, *y_limits)


class TrackingPlot:
    """Tip position x vs target x_d per task axis, in millimetres from the first target."""

    def __init__(
        self,
        axes: Axes,
        names: Sequence[str] = ("x", "z"),
        legend_loc: LegendLocation = "lower right",
    ) -> None:
        self.axes = axes
        self.targets, self.positions = [], []
        for k, name in enumerate(names):
            color = AXIS_COLORS[k % len(AXIS_COLORS)]
            (target,) = axes.plot([], [], "--", color=color, linewidth=1.0, label=f"{name}_d")
            (position,) = axes.plot([], [], color=color, linewidth=1.3, label=name)
            self.targets.append(target)
            self.positions.append(position)
        axes.set_xlabel("time [s]", fontsize=_SMALL)
        axes.set_ylabel("tip − start target [mm]", fontsize=_SMALL)
        # A fixed place ("best" would move with the data and leave the blitted background).
        axes.legend(fontsize=_SMALL - 1, frameon=False, ncol=2, loc=legend_loc)
        self.title = _finish(axes)

    @property
    def changing(self) -> list[Artist]:
        return [*self.targets, *self.positions, self.title]

    def update(
        self, t_s: np.ndarray, position_m: np.ndarray, target_m: np.ndarray, *, title: str = ""
    ) -> Limits:
        """Show this motion; return the limits (x [s], y [mm]).

        Args:
            t_s: Time [s], shape (N,).
            position_m: Tip position [m], shape (N, axes).
            target_m: Target x_d [m], shape (N, axes).
        """
        position = np.asarray(position_m, dtype=float).reshape(len(t_s), len(self.targets))
        target = np.asarray(target_m, dtype=float).reshape(len(t_s), len(self.targets))
        origin = target[0] if len(target) else np.zeros(len(self.targets))
        shown = []
        for k, (target_line, position_line) in enumerate(
            zip(self.targets, self.positions, strict=True)
        ):
            target_mm, position_mm = (
                1e3 * (target[:, k] - origin[k]),
                1e3 * (position[:, k] - origin[k]),
            )
            target_line.set_data(t_s, target_mm)
            position_line.set_data(t_s, position_mm)
            shown += [target_mm, position_mm]
        x_limits = padded(np.asarray(t_s, dtype=float))
        y_limits = rounded_out(np.concatenate(shown) if shown else np.zeros(0))
        self.axes.set_xlim(*x_limits)
        self.axes.set_ylim(*y_limits)
        self.title.text.set_text(title)
        return (*x_limits, *y_limits)


class TextTable:
    """A text table (e.g. textbook claims next to measured numbers) filling ``axes``, with a
    fixed header and number of rows; :meth:`update` sets the cells' text.

    The header and the first column (the row labels) are drawn with the table; the other cells
    are :class:`OverlaidText` s (``changing``): a blitted update draws only those.

    Args:
        header: Column titles.
        n_rows: Rows below the header.
        column_widths: Fractions of the axes width per column (default: equal).
    """

    def __init__(
        self,
        axes: Axes,
        header: Sequence[str],
        n_rows: int,
        *,
        font_size: float = 6.5,
        column_widths: Sequence[float] | None = None,
    ) -> None:
        self.header = tuple(header)
        self.n_rows = n_rows
        axes.set_axis_off()
        table = axes.table(
            cellText=[[""] * len(header) for _ in range(n_rows)],
            colLabels=list(header),
            loc="center",
            cellLoc="left",
            colLoc="left",
            colWidths=None if column_widths is None else list(column_widths),
        )
        table.auto_set_font_size(False)
        table.set_fontsize(font_size)
        table.scale(1.0, 1.1)
        # matplotlib makes the rows as tall as a 10 pt text at the figure's dpi: they grow with
        # the text scale (lab.plots.render), but no taller than the axes hold them (the table is
        # centred on its axes, and would run over their title).
        rows_height = (n_rows + 1) * table[0, 0].get_height()
        if rows_height > 1.0:
            table.scale(1.0, 1.0 / rows_height)
        # The texts' inset from the left border is a fraction of the cell's width: it shrinks as
        # the text grows, so that a column keeps room for the text it was sized for.
        inset = Cell.PAD / text_scale(axes.get_figure(root=True))  # type: ignore[arg-type]
        for (row_index, _), cell in table.get_celld().items():
            cell.PAD = inset
            cell.set_linewidth(0.3)
            if row_index == 0:
                cell.set_facecolor("#e8eef5")
                cell.get_text().set_fontweight("bold")
        self.table: Table = table
        self.cells = [
            OverlaidText(table[row, column].get_text(), reuse_pixels=True)
            for row in range(1, n_rows + 1)
            for column in range(1, len(header))
        ]
        title = axes.set_title("", fontsize=_SMALL + 0.5, loc="left")
        self.title = OverlaidText(title, reuse_pixels=True, in_composite=False)

    @property
    def changing(self) -> list[Artist]:
        return [*self.cells, self.title]

    @property
    def row_labels(self) -> tuple[str, ...]:
        """The first column's texts: part of the background (of a blitter's view)."""
        return tuple(self.table[row, 0].get_text().get_text() for row in range(1, self.n_rows + 1))

    def update(self, rows: Sequence[Sequence[str]], *, title: str = "") -> None:
        """Fill the cells with ``rows`` (``n_rows`` of them, as long as the header)."""
        if len(rows) != self.n_rows:
            raise ValueError(f"this table has {self.n_rows} rows, got {len(rows)}")
        for row in rows:
            if len(row) != len(self.header):
                raise ValueError(f"every row needs {len(self.header)} cells, got {len(row)}: {row}")
        for row_index, row in enumerate(rows, start=1):
            for column, text in enumerate(row):
                self.table[row_index, column].get_text().set_text(text)
        self.title.text.set_text(title)


def draw_force_displacement(
    axes: Axes,
    displacement_m: np.ndarray,
    force_n: np.ndarray,
    stiffness_n_m: float,
    *,
    measured_stiffness_n_m: float | None = None,
    title: str = "",
) -> None:
    """:class:`ForceDisplacementPlot` built and shown once (the arguments of its ``update``)."""
    ForceDisplacementPlot(axes).update(
        displacement_m,
        force_n,
        stiffness_n_m,
        measured_stiffness_n_m=measured_stiffness_n_m,
        title=title,
    )


def draw_contact_force(
    axes: Axes,
    t_s: np.ndarray,
    commanded_n: np.ndarray,
    measured_n: np.ndarray,
    *,
    title: str = "",
) -> None:
    """:class:`ContactForcePlot` built and shown once (the arguments of its ``update``)."""
    ContactForcePlot(axes).update(t_s, commanded_n, measured_n, title=title)


def draw_tracking(
    axes: Axes,
    t_s: np.ndarray,
    position_m: np.ndarray,
    target_m: np.ndarray,
    *,
    names: Sequence[str] = ("x", "z"),
    title: str = "",
) -> None:
    """:class:`TrackingPlot` built and shown once (the arguments of its ``update``)."""
    TrackingPlot(axes, names).update(t_s, position_m, target_m, title=title)


def draw_comparison_table(
    axes: Axes,
    header: Sequence[str],
    rows: Sequence[Sequence[str]],
    *,
    title: str = "",
    font_size: float = 6.5,
    column_widths: Sequence[float] | None = None,
) -> None:
    """:class:`TextTable` built and filled once with ``rows``."""
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"every row needs {len(header)} cells, got {len(row)}: {row}")
    table = TextTable(axes, header, len(rows), font_size=font_size, column_widths=column_widths)
    table.update(rows, title=title)


def _finish(axes: Axes) -> OverlaidText:
    """Ticks and grid of a contact plot; its (left) title, empty until an update sets it."""
    axes.tick_params(labelsize=_SMALL - 1)
    axes.grid(True, linewidth=0.3, alpha=0.5)
    title = axes.set_title("", fontsize=_SMALL + 0.5, loc="left")
    return OverlaidText(title, reuse_pixels=True, in_composite=False)
