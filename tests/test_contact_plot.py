"""The contact plots draw on a given figure, with a unit on every axis."""

from __future__ import annotations

import numpy as np
import pytest

from lab.plots import figure_to_png, new_figure
from lab.plots.contact import (
    draw_comparison_table,
    draw_contact_force,
    draw_force_displacement,
    draw_tracking,
)


def test_every_contact_plot_labels_its_axes_with_units() -> None:
    figure = new_figure()
    a, b, c, d = figure.subplots(2, 2).ravel()
    t = np.linspace(0.0, 1.0, 50)
    draw_force_displacement(
        a,
        -np.linspace(0, 0.02, 50),
        -np.linspace(0, 10, 50),
        500.0,
        measured_stiffness_n_m=510.0,
        title="push",
    )
    draw_contact_force(b, t, np.full(50, 10.0), 10 * (1 - np.exp(-5 * t)))
    draw_tracking(c, t, np.column_stack([t, t]), np.column_stack([t, 0 * t]))
    draw_comparison_table(d, ("", "a", "b"), [["x", "1", "2"]])
    for axes in (a, b, c):
        for label in (axes.get_xlabel(), axes.get_ylabel()):
            assert "[" in label and "]" in label, f"axis label {label!r} has no unit"
    assert len(figure_to_png(figure)) > 1000


def test_the_stiffness_line_has_slope_k_d() -> None:
    figure = new_figure()
    axes = figure.subplots()
    draw_force_displacement(axes, np.array([-0.01, 0.02]), np.array([-5.0, 10.0]), 400.0)
    line = axes.get_lines()[1]
    x_mm, force = line.get_xdata(), line.get_ydata()
    slope_n_m = (force[1] - force[0]) / ((x_mm[1] - x_mm[0]) / 1e3)  # type: ignore[operator,index]
    assert slope_n_m == pytest.approx(400.0), f"the K_d line should rise 400 N/m, got {slope_n_m}"


def test_a_table_row_of_the_wrong_length_is_refused() -> None:
    axes = new_figure().subplots()
    with pytest.raises(ValueError, match="3 cells"):
        draw_comparison_table(axes, ("", "a", "b"), [["x", "1"]])
