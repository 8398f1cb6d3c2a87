"""Contact plots: stiffness line over measured points, contact force, tracking, a comparison table.

Each function draws on a given :class:`~matplotlib.axes.Axes` (never pyplot) and labels every
axis with its unit; a lesson arranges them on its report figure.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes

COMMANDED_COLOR = "#1f77b4"
MEASURED_COLOR = "#d62728"
TARGET_COLOR = "#444444"
AXIS_COLORS = ("#1f77b4", "#2ca02c")
_SMALL = 7


def draw_force_displacement(
    axes: Axes,
    displacement_m: np.ndarray,
    force_n: np.ndarray,
    stiffness_n_m: float,
    *,
    measured_stiffness_n_m: float | None = None,
    title: str = "",
) -> None:
    """Measured (displacement, force) points and the line F = K_d·Δx through the origin.

    Args:
        axes: Where to draw.
        displacement_m: Tip displacement from the unloaded position [m], shape (N,).
        force_n: External force at each sample [N], shape (N,).
        stiffness_n_m: K_d, the slope of the line drawn [N/m].
        measured_stiffness_n_m: The fitted slope, drawn dashed if given [N/m].
        title: Axes title.
    """
    displacement_mm = 1e3 * np.asarray(displacement_m, dtype=float)
    force = np.asarray(force_n, dtype=float)
    axes.plot(
        displacement_mm,
        force,
        ".",
        color=MEASURED_COLOR,
        markersize=2.5,
        alpha=0.5,
        label="measured",
    )
    finite = displacement_mm[np.isfinite(displacement_mm)]
    span = float(np.max(np.abs(finite))) if finite.size else 1.0
    line_mm = np.linspace(-span, span, 2) if span > 0 else np.array([-1.0, 1.0])
    axes.plot(
        line_mm,
        stiffness_n_m * line_mm / 1e3,
        color=COMMANDED_COLOR,
        linewidth=1.5,
        label=f"K_d = {stiffness_n_m:.0f} N/m",
    )
    if measured_stiffness_n_m is not None and np.isfinite(measured_stiffness_n_m):
        axes.plot(
            line_mm,
            measured_stiffness_n_m * line_mm / 1e3,
            "--",
            color="k",
            linewidth=1.0,
            label=f"fit {measured_stiffness_n_m:.0f} N/m",
        )
    axes.axhline(0.0, color="0.7", linewidth=0.6)
    axes.axvline(0.0, color="0.7", linewidth=0.6)
    axes.set_xlabel("displacement Δx [mm]", fontsize=_SMALL)
    axes.set_ylabel("external force [N]", fontsize=_SMALL)
    axes.legend(fontsize=_SMALL - 1, frameon=False, loc="upper left")
    _finish(axes, title)


def draw_contact_force(
    axes: Axes,
    t_s: np.ndarray,
    commanded_n: np.ndarray,
    measured_n: np.ndarray,
    *,
    title: str = "",
) -> None:
    """Contact force over time: what the controller asked for and what the wall pushed back.

    Args:
        t_s: Time [s], shape (N,).
        commanded_n: Commanded force along the surface normal [N], shape (N,).
        measured_n: Measured contact force along the normal [N], shape (N,).
    """
    axes.plot(t_s, commanded_n, color=COMMANDED_COLOR, linewidth=1.0, label="commanded")
    axes.plot(t_s, measured_n, color=MEASURED_COLOR, linewidth=1.2, label="measured (F/T)")
    axes.set_xlabel("time [s]", fontsize=_SMALL)
    axes.set_ylabel("force on the wall [N]", fontsize=_SMALL)
    axes.legend(fontsize=_SMALL - 1, frameon=False, loc="upper left")
    _finish(axes, title)


def draw_tracking(
    axes: Axes,
    t_s: np.ndarray,
    position_m: np.ndarray,
    target_m: np.ndarray,
    *,
    names: Sequence[str] = ("x", "z"),
    title: str = "",
) -> None:
    """Tip position x vs target x_d per task axis, in millimetres from the first target.

    Args:
        t_s: Time [s], shape (N,).
        position_m: Tip position [m], shape (N, axes).
        target_m: Target x_d [m], shape (N, axes).
        names: Axis names for the legend.
    """
    position = np.asarray(position_m, dtype=float)
    target = np.asarray(target_m, dtype=float)
    origin = target[0] if len(target) else np.zeros(position.shape[1])
    for k, name in enumerate(names):
        color = AXIS_COLORS[k % len(AXIS_COLORS)]
        axes.plot(
            t_s,
            1e3 * (target[:, k] - origin[k]),
            "--",
            color=color,
            linewidth=1.0,
            label=f"{name}_d",
        )
        axes.plot(t_s, 1e3 * (position[:, k] - origin[k]), color=color, linewidth=1.3, label=name)
    axes.set_xlabel("time [s]", fontsize=_SMALL)
    axes.set_ylabel("tip − start target [mm]", fontsize=_SMALL)
    axes.legend(fontsize=_SMALL - 1, frameon=False, ncol=2, loc="best")
    _finish(axes, title)


def draw_comparison_table(
    axes: Axes,
    header: Sequence[str],
    rows: Sequence[Sequence[str]],
    *,
    title: str = "",
    font_size: float = 6.5,
    column_widths: Sequence[float] | None = None,
) -> None:
    """A text table (e.g. textbook claims next to measured numbers) filling ``axes``.

    Args:
        header: Column titles.
        rows: One sequence of cell strings per row, as long as ``header``.
        column_widths: Fractions of the axes width per column (default: equal).
    """
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"every row needs {len(header)} cells, got {len(row)}: {row}")
    axes.set_axis_off()
    table = axes.table(
        cellText=[list(row) for row in rows],
        colLabels=list(header),
        loc="center",
        cellLoc="left",
        colLoc="left",
        colWidths=None if column_widths is None else list(column_widths),
    )
    table.auto_set_font_size(False)
    table.set_fontsize(font_size)
    table.scale(1.0, 1.1)
    for (row_index, _), cell in table.get_celld().items():
        cell.set_linewidth(0.3)
        if row_index == 0:
            cell.set_facecolor("#e8eef5")
            cell.get_text().set_fontweight("bold")
    if title:
        axes.set_title(title, fontsize=_SMALL + 0.5, loc="left")


def _finish(axes: Axes, title: str) -> None:
    axes.tick_params(labelsize=_SMALL - 1)
    axes.grid(True, linewidth=0.3, alpha=0.5)
    if title:
        axes.set_title(title, fontsize=_SMALL + 0.5, loc="left")
