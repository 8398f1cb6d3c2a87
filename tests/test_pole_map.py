"""The pole map draws each pole set with its own marker, on a labelled ζ / ωn grid."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from lab.linearization import linearize
from lab.plots.pole_map import draw_pole_map
from lab.plots.render import figure_to_rgb, new_figure
from lab.sim import load_model
from lab.state_feedback_design import lqr, poles_from_wn_zeta

OPEN_LOOP = np.array([3.7, -4.1])  # the joint above the horizontal [rad/s]
CLOSED_LOOP = poles_from_wn_zeta(8.0, 0.7)
OBSERVER = poles_from_wn_zeta(40.0, 0.7)


def pole_lines(axes: Axes) -> dict[str, Line2D]:
    """The marker-only lines (the pole sets), by legend label."""
    return {
        str(line.get_label()): line
        for line in axes.get_lines()
        if line.get_linestyle() == "None" and line.get_marker() not in (None, "None", "")
    }


def test_the_pole_map_draws_onto_the_figure() -> None:
    blank = figure_to_rgb(new_figure())
    figure = new_figure()
    draw_pole_map(figure, OPEN_LOOP, CLOSED_LOOP, OBSERVER)
    image = figure_to_rgb(figure)
    changed = np.mean(np.abs(image.astype(int) - blank.astype(int)).max(axis=2) > 30)
    assert changed > 0.02, f"only {changed:.2%} of the pixels were drawn on"
    # Each pole set's colour appears in the image: open loop red, closed loop blue.
    for name, rgb in (("open loop", (214, 39, 40)), ("closed loop", (31, 119, 180))):
        present = (np.abs(image.astype(int) - rgb).max(axis=2) < 12).sum()
        assert present > 30, f"the {name} markers should be visible ({present} pixels)"


def test_each_pole_set_has_one_marker_per_pole_and_its_own_marker_shape() -> None:
    figure = new_figure()
    axes = draw_pole_map(figure, OPEN_LOOP, CLOSED_LOOP, OBSERVER)
    lines = pole_lines(axes)
    counts = {label: np.size(line.get_xdata()) for label, line in lines.items()}
    assert counts == {"open loop (2)": 2, "closed loop (2)": 2, "observer (2)": 2}, counts
    markers = {line.get_marker() for line in lines.values()}
    assert len(markers) == 3, f"each pole set needs its own marker, got {markers}"
    legend = axes.get_legend()
    assert legend is not None, "the pole map needs a legend"
    labels = [text.get_text() for text in legend.get_texts()]
    assert labels == ["open loop (2)", "closed loop (2)", "observer (2)"], labels


def test_the_axes_carry_units_and_a_labelled_zeta_and_wn_grid() -> None:
    figure = new_figure()
    axes = draw_pole_map(figure, OPEN_LOOP, CLOSED_LOOP, zetas=(0.3, 0.7), wns_rad_s=(5.0, 10.0))
    assert "[rad/s]" in axes.get_xlabel() and "[rad/s]" in axes.get_ylabel(), (
        f"axes should state rad/s: {axes.get_xlabel()!r}, {axes.get_ylabel()!r}"
    )
    texts = {text.get_text() for text in axes.texts}
    for label in ("0.3", "0.7", "5", "10", "unstable", "grid: ζ rays,\nωn circles [rad/s]"):
        assert label in texts, f"the grid label {label!r} is missing; found {sorted(texts)}"
    assert len(pole_lines(axes)) == 2, "without an observer only two pole sets are drawn"
    (left, right), (bottom, top) = axes.get_xlim(), axes.get_ylim()
    for pole in np.concatenate([OPEN_LOOP, CLOSED_LOOP]):
        assert left < pole.real < right and bottom < pole.imag < top, (
            f"the pole {pole:.2f} lies outside the view {left, right} × {bottom, top}"
        )


@pytest.mark.parametrize("size_in", [(3.0, 2.4), (6.4, 4.8)])
def test_no_two_grid_labels_overlap_on_a_small_or_a_large_map(size_in: tuple[float, float]) -> None:
    figure = new_figure()
    figure.set_size_inches(*size_in)
    axes = draw_pole_map(figure, OPEN_LOOP, CLOSED_LOOP, OBSERVER)
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    boxes = [(text.get_text(), text.get_window_extent(renderer)) for text in axes.texts]
    for k, (name, box) in enumerate(boxes):
        for other, other_box in boxes[k + 1 :]:
            assert not box.overlaps(other_box), f"the labels {name!r} and {other!r} overlap"


def test_systems_are_accepted_in_place_of_pole_arrays() -> None:
    import control

    plant = linearize(load_model("arm2.xml"), [0.6, 0.8])
    design = lqr(plant.A, plant.B, np.eye(4), np.eye(2))
    closed = control.ss(plant.A - plant.B @ design.K, plant.B, plant.C, 0)
    axes = draw_pole_map(new_figure(), plant.continuous(), closed)
    counts = {label: np.size(line.get_xdata()) for label, line in pole_lines(axes).items()}
    assert counts == {"open loop (4)": 4, "closed loop (4)": 4}, counts
    drawn_xy = np.asarray(pole_lines(axes)["closed loop (4)"].get_xydata())
    drawn = np.sort_complex(drawn_xy[:, 0] + 1j * drawn_xy[:, 1])
    assert drawn == pytest.approx(np.sort_complex(design.closed_loop_poles)), "the LQR poles"
