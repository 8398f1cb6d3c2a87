"""The Ziegler–Nichols lesson's report: the live step (angle and torque) and the rules' gains.

It is on the slider-to-plot path, so its artists are built once per figure and then only
updated, and the figure is blitted (:class:`~lab.plots.render.BlittedFigure`). What the gain
slider does not change — the title with the model's Ku and Tu, the gains the tables give from
them, the legend — stays in the stored background; the curves and the rows that do change are
drawn again. The angle is shown on a scale of the step, the torque on a scale of Ku × step, so
most slider changes keep the background.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.transforms import offset_copy

from lab.controllers.pid import PidGains
from lab.lesson import LessonRun
from lab.plots.render import (
    BlittedFigure,
    figure_state,
    register_blitter,
    scaled_layout,
    text_scale,
)
from lessons.ziegler_nichols.model import RULES, Metrics, Params

#: The plots' right edge and the table's left edge [figure fraction] at text scale 1; the table's
#: column holds text, so it widens with the text scale (:func:`_columns`).
PLOTS_RIGHT = 0.62
TABLE_LEFT = 0.65
#: The plots' top edge [figure fraction] at text scale 1: the legend's top, beside the title.
PLOTS_TOP = 0.92
#: The table: a heading, a row per rule, the live step's ratios and the challenges; each row a
#: label and a value VALUE_COLUMN characters to its right. Its top [figure fraction] at text
#: scale 1, under the legend.
TABLE_FONT_PT = 7.0
TABLE_TOP = 0.80
VALUE_COLUMN = 15
TABLE_LABELS = (
    "gains from the model's Ku, Tu",
    *RULES,
    "decay ratio",
    "peak ratio",
    "challenges",
)
#: Values that a run changes (the rest change only with the plant: in the background).
CHANGING_VALUES = (1 + RULES.index("manual_p"), *range(1 + len(RULES), len(TABLE_LABELS)))


@dataclass
class _Report:
    """The persistent artists of one report figure."""

    figure: Figure
    angle: Axes
    torque: Axes
    q_ref: Line2D
    q: Line2D
    tau: Line2D
    values: tuple[Text, ...]
    blitted: BlittedFigure

    def changing(self) -> list[Artist]:
        """The curves, then the values a run changes (a full draw layers texts over lines)."""
        return [self.q_ref, self.q, self.tau, *(self.values[row] for row in CHANGING_VALUES)]

    def is_current(self) -> bool:
        return self.angle in self.figure.axes and self.torque in self.figure.axes


def _build(figure: Figure) -> _Report:
    figure.clear()
    figure.set_layout_engine(None)  # a fixed layout: constrained layout re-measures every text
    angle, torque = figure.subplots(2, 1, sharex=True)
    plots_right, table_left = _columns(figure)
    layout = scaled_layout(figure, left=0.095, top=PLOTS_TOP, bottom=0.1, hspace=0.1)
    figure.subplots_adjust(right=plots_right, **layout)
    q_ref = angle.plot([], [], "k--", lw=1, label="reference")[0]
    q = angle.plot([], [], label="q")[0]
    angle.set_ylabel("angle [rad]")
    # Beside the plots, where no curve crosses it: it stays in the blitted background. Its top
    # is the plots' top, so a title that runs on over the table's column (text scale > 1,
    # draw_report) stays clear of it.
    angle.legend(loc="upper left", bbox_to_anchor=(table_left, layout["top"]), fontsize=8,
                 bbox_transform=figure.transFigure, frameon=False, borderaxespad=0.0,
                 ncol=2)  # fmt: skip
    tau = torque.plot([], [], color="tab:red")[0]
    torque.set_ylabel("torque [N·m]")
    torque.set_xlabel("time [s]")
    values = _table(angle, TABLE_LABELS, table_left, scaled_layout(figure, top=TABLE_TOP)["top"])
    report = _Report(figure, angle, torque, q_ref, q, tau, values, BlittedFigure(figure, []))
    report.blitted.changing = report.changing()
    report.blitted.set_animated(True)
    register_blitter(figure, report.blitted)
    return report


def _columns(figure: Figure) -> tuple[float, float]:
    """The plots' right edge and the table's left edge [figure fraction]: the table's column
    (and the gap before it) as wide against the text as at text scale 1."""
    scale = text_scale(figure)
    table_left = 1.0 - (1.0 - TABLE_LEFT) * scale
    return table_left - (TABLE_LEFT - PLOTS_RIGHT) * scale, table_left


def _table(axes: Axes, labels: tuple[str, ...], left: float, top: float) -> tuple[Text, ...]:
    """Monospace rows from (``left``, ``top``) [figure fraction] down, drawn by ``axes``: each
    label and each value its own one-line text on its row's baseline (so a value drawn again
    sits exactly where a full draw puts it, beside its label); returns the (empty) values."""
    figure = axes.get_figure(root=True)
    assert isinstance(figure, Figure)
    probe = Text(text="0" * 10, figure=figure, fontsize=TABLE_FONT_PT, family="monospace")
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    char_pt = float(probe.get_window_extent(renderer).width) / 10 * 72 / figure.dpi

    def cell(row: int, column: int, text: str) -> Text:
        place = offset_copy(figure.transFigure, figure, x=column * char_pt,
                            y=-(row + 1) * 1.3 * TABLE_FONT_PT, units="points")  # fmt: skip
        return axes.text(left, top, text, transform=place, va="baseline",
                         ha="left", fontsize=TABLE_FONT_PT, family="monospace")  # fmt: skip

    for row, label in enumerate(labels):
        cell(row, 0, label)
    return tuple(cell(row, VALUE_COLUMN, "") for row in range(len(labels)))


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """The live step (angle and torque) and the rules' gains from the model's Ku, Tu.

    A figure drawn by this function before is updated in place (fast); any other is rebuilt.
    """
    report = figure_state(figure).get("ziegler_nichols_report")
    if report is None or not report.is_current():
        report = figure_state(figure)["ziegler_nichols_report"] = _build(figure)
    p, m, trace = run.params, run.metrics, run.result.trace
    t, q_ref, q, tau = trace.t_s, trace.q_ref[:, 0], trace.q[:, 0], trace.tau[:, 0]
    report.q_ref.set_data(t, q_ref)
    report.q.set_data(t, q)
    report.tau.set_data(t, tau)
    mode = f"relay ±{p.relay_amplitude_nm:g} N·m" if p.live_relay else p.rule
    # At a larger text scale the title is wider than the narrower plots: it starts at their
    # left edge and runs on over the table's column, empty at its height (the legend is below).
    title_loc: Literal["center", "left"] = "center" if text_scale(figure) <= 1.0 else "left"
    report.angle.set_title(
        f"{mode}: Ku = {m.ku_model:.3g} N·m/rad, Tu = {m.tu_model:.3g} s (model)", loc=title_loc
    )
    for rule, gains in m.gains.items():
        report.values[1 + RULES.index(rule)].set_text(gain_text(gains))
    response, passed = m.response, sum(c.passed for c in run.challenges)
    report.values[-3].set_text(f"{response.decay_ratio:.2f}")
    report.values[-2].set_text(f"{response.peak_ratio:.2f}")
    report.values[-1].set_text(f"{passed}/{len(run.challenges)} passed")
    start, end = (float(t[0]), float(t[-1])) if len(t) else (0.0, 1.0)
    pad = 0.05 * max(end - start, 1e-3)  # as autoscaling pads time
    # The angle on a scale of the step (−0.1 to 1.2 steps, by quarter steps); the torque on a
    # scale of Ku × step, what the ultimate gain applies to the step (−0.25 to 1.25, by quarters).
    q0, tau0 = p.operating_angle_rad, float(tau[0]) if len(tau) else 0.0
    torque_scale = m.ku_model * p.step_rad if math.isfinite(m.ku_model) else 0.0
    limits = (
        (start - pad, end + pad),
        scaled_limits(np.concatenate([q_ref, q]), q0, p.step_rad / 4, (-0.4, 4.8)),
        scaled_limits(tau, tau0, torque_scale / 4, (-1.0, 5.0)),
    )
    report.angle.set_xlim(*limits[0])
    report.angle.set_ylim(*limits[1])
    report.torque.set_ylim(*limits[2])
    static = [text.get_text() for k, text in enumerate(report.values) if k not in CHANGING_VALUES]
    report.blitted.view = (limits, report.angle.get_title(title_loc), tuple(static))


def gain_text(gains: PidGains) -> str:
    return f"kp {gains.kp:.3g}  ki {gains.ki:.3g}  kd {gains.kd:.3g}"


def scaled_limits(
    values: np.ndarray, origin: float, unit: float, default_units: tuple[float, float]
) -> tuple[float, float]:
    """``origin`` + ``default_units`` × ``unit``, widened by whole units to fit the finite
    ``values`` with a 5 % margin: one scale for most slider settings (the view, and the blitted
    background, stays), on which runs compare at a glance."""
    unit = abs(unit) if unit else 1.0
    low, high = (origin + units * unit for units in default_units)
    finite = values[np.isfinite(values)]
    if finite.size:
        data_low, data_high = float(finite.min()), float(finite.max())
        pad = 0.05 * (data_high - data_low)
        if data_low - pad < low:
            low = origin + unit * math.floor((data_low - pad - origin) / unit)
        if data_high + pad > high:
            high = origin + unit * math.ceil((data_high + pad - origin) / unit)
    return low, high
