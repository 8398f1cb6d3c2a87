"""The frequency-response lesson's report: the Bode chart beside the step.

It is on the slider-to-plot path, so its artists are built once per figure and then only
updated, and the figure is blitted (:class:`~lab.plots.render.BlittedFigure`): the Bode axes
keep fixed limits and the step is shown on a scale of its size, so most slider changes redraw
only the curves and the texts that changed over a stored background. Text is most of what a
blit costs, so the legends and the metrics' labels sit outside the curves, in the background.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.transforms import offset_copy

from lab.analysis.chirp import FrequencyResponseEstimate
from lab.lesson import (
    LessonRun,
)
from lab.plots.bode import (
    BodeChart,
    BodeCurve,
    bode_layout,
    heading,
)
from lab.plots.render import (
    BlittedFigure,
    figure_state,
    register_blitter,
    scaled_layout,
    text_scale,
)
from lab.plots.step_response import settled_note, settling_text
from lessons.frequency_response.model import (
    CHART_RANGE_HZ,
    STEP_TIME_S,
    Metrics,
    Params,
    cached_margins,
    chart_curves,
    loop_of,
    model_step,
)

#: The styles of the Bode chart's curves: the sampled loop, the textbook loop (L only).
LOOP_STYLES = (
    BodeCurve(np.zeros(0), np.zeros(0), "L, sampled model"),
    BodeCurve(np.zeros(0), np.zeros(0), "L, textbook", "0.45", "--"),
)
CLOSED_LOOP_COLOR = "#2ca02c"


# -- the Bode pair (also the chirp experiment's) ---------------------------------------------------


@dataclass
class BodePair:
    """The open loop's Bode chart with the closed loop's magnitude and its bandwidth mark.

    Its legend lists what is drawn (the measured points only when there are some) under
    fixed labels, so that it can stay in a blitted background: the bandwidth's value is in
    the report's metrics.
    """

    chart: BodeChart
    closed_loop: Line2D
    bandwidth: Line2D
    legend_entries: tuple[Artist, ...] = ()

    @classmethod
    def build(cls, magnitude: Axes, phase: Axes) -> BodePair:
        chart = BodeChart(magnitude, phase, LOOP_STYLES)
        closed_loop = magnitude.plot(
            [], [], color=CLOSED_LOOP_COLOR, ls=":", lw=1.4, label="T (closed loop)"
        )[0]
        bandwidth = magnitude.plot(
            [], [], "v", color=CLOSED_LOOP_COLOR, ms=6, label="bandwidth (T at −3 dB)"
        )[0]
        magnitude.set_ylim(-80, 60)
        phase.set_ylim(-450, 0)
        phase.set_yticks([-450, -360, -270, -180, -90, 0])
        magnitude.set_xlim(*CHART_RANGE_HZ)
        return cls(chart, closed_loop, bandwidth)

    @property
    def changing(self) -> list[Artist]:
        return [*self.chart.changing, self.closed_loop, self.bandwidth]

    @property
    def view(self) -> tuple[str, ...]:
        """What shapes the chart's background: its legend's entries (the limits are fixed)."""
        return tuple(str(entry.get_label()) for entry in self.legend_entries)

    def update(self, params: Params, measured: FrequencyResponseEstimate | None) -> None:
        """Show the loop of ``params`` (and ``measured`` points)."""
        sampled, textbook, closed = chart_curves(loop_of(params), loop_of(params, sampled=False))
        margins = cached_margins(loop_of(params))
        self.chart.update([sampled, textbook], margins, measured)
        with np.errstate(divide="ignore"):  # |T| = 0 without gains
            self.closed_loop.set_data(closed.frequency_hz, 20 * np.log10(np.abs(closed.response)))
        has_bandwidth = math.isfinite(margins.bandwidth_hz)
        self.bandwidth.set_visible(has_bandwidth)
        self.bandwidth.set_data([margins.bandwidth_hz], [-3.0])
        magnitude = self.chart.magnitude
        entries = (*self.chart.legend_handles(magnitude), self.closed_loop)
        entries += (self.bandwidth,) if has_bandwidth else ()
        if entries != self.legend_entries:
            magnitude.legend(handles=list(entries), loc="lower left", fontsize=6.5)
            self.legend_entries = entries


def draw_bode_pair(
    magnitude: Axes, phase: Axes, params: Params, measured: FrequencyResponseEstimate | None
) -> BodePair:
    """The open-loop Bode chart of ``params`` with its margins, the closed loop's magnitude and
    bandwidth, and the ``measured`` points."""
    pair = BodePair.build(magnitude, phase)
    pair.update(params, measured)
    return pair


# -- the report ----------------------------------------------------------------------------------

#: The step's axes end this high in the figure [figure fraction] at text scale 1; the metrics
#: table is below. The space under them holds text: it grows with the text scale (_under_step).
STEP_BOTTOM = 0.39
#: The step's legend is a row under its axes, this high [figure fraction] at text scale 1.
LEGEND_TOP = 0.29
#: The metrics table under the step: a row per label, its value after VALUE_COLUMN characters;
#: its top [figure fraction] at text scale 1; its monospace font [pt].
METRIC_LABELS = ("overshoot", "settling", "bandwidth", "crossover", "closed loop", "challenge")
VALUE_COLUMN = 12
TABLE_TOP = 0.24
TABLE_FONT_PT = 7.5
#: The table's widest row [characters]: a label's column and the longest value
#: ("sim 100.0 %  model 100.0 %"), which has to stay inside the image.
TABLE_WIDTH_CHARS = VALUE_COLUMN + 26


@dataclass(frozen=True)
class MetricsTable:
    """Monospace rows of a label and a value, outside the data area: the labels stay in a
    blitted background, only the values are drawn again (text is most of a blit's cost).

    Each cell is its own one-line text on its row's baseline, so a value sits exactly beside
    its label whatever either contains.
    """

    labels: tuple[Text, ...]
    values: tuple[Text, ...]

    @classmethod
    def build(cls, axes: Axes, labels: Sequence[str], left: float, top: float) -> MetricsTable:
        """Rows from (``left``, ``top``) [figure fraction] down, drawn by ``axes``."""
        figure = axes.get_figure(root=True)
        assert isinstance(figure, Figure)
        char_pt = _char_width_pt(figure)

        def cell(row: int, column: int, text: str) -> Text:
            place = offset_copy(figure.transFigure, figure, x=column * char_pt,
                                y=-(row + 1) * 1.25 * TABLE_FONT_PT, units="points")  # fmt: skip
            return axes.text(left, top, text, transform=place, va="baseline", ha="left",
                             fontsize=TABLE_FONT_PT, family="monospace")  # fmt: skip

        return cls(
            tuple(cell(row, 0, label) for row, label in enumerate(labels)),
            tuple(cell(row, VALUE_COLUMN, "") for row in range(len(labels))),
        )

    def show(self, values: Sequence[str]) -> None:
        for text, value in zip(self.values, values, strict=True):
            text.set_text(value)


def _char_width_pt(figure: Figure) -> float:
    """The advance of one character of the table's monospace font [pt], measured."""
    probe = Text(text="0" * 10, figure=figure, fontsize=TABLE_FONT_PT, family="monospace")
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    return float(probe.get_window_extent(renderer).width) / 10 * 72 / figure.dpi


@dataclass
class _Report:
    """The persistent artists of one report figure."""

    figure: Figure
    axes: dict[str, Axes]
    bode: BodePair
    bode_heading: Text
    reference: Line2D
    sim: Line2D
    model: Line2D
    step_heading: Text
    table: MetricsTable
    blitted: BlittedFigure

    def changing(self) -> list[Artist]:
        """Everything a run changes, in the order a full draw layers it (by z-order)."""
        artists = [
            *self.bode.changing,
            self.bode_heading,
            self.reference,
            self.sim,
            self.model,
            *self.table.values,
        ]
        return sorted(artists, key=lambda artist: artist.get_zorder())  # stable: ties in order

    def is_current(self) -> bool:
        return all(axes in self.figure.axes for axes in self.axes.values())


@dataclass(frozen=True)
class _UnderStep:
    """Where the step's axes end and what is under them goes [figure fractions]."""

    step_bottom: float
    legend_top: float
    table_top: float
    #: The legend's and the table's left edge: the step axes' left edge, or further left as
    #: far as the table's widest row needs to end within the axes' right edge (at a larger
    #: text scale the table is wider than the axes; under the axes' tick labels is room).
    left: float


def _under_step(figure: Figure, axes_left: float, axes_right: float) -> _UnderStep:
    scale = text_scale(figure)
    step_bottom = scaled_layout(figure, bottom=STEP_BOTTOM)["bottom"]
    table_width = TABLE_WIDTH_CHARS * _char_width_pt(figure) / 72 * figure.dpi / figure.bbox.width
    return _UnderStep(
        step_bottom,
        step_bottom - (STEP_BOTTOM - LEGEND_TOP) * scale,
        step_bottom - (STEP_BOTTOM - TABLE_TOP) * scale,
        min(axes_left, axes_right - table_width),
    )


def _build(figure: Figure) -> _Report:
    axes = bode_layout(figure, "step")
    bode = BodePair.build(axes["magnitude"], axes["phase"])
    bode_heading = heading(axes["magnitude"], "")
    step = axes["step"]
    frame = step.get_position()
    under = _under_step(figure, frame.x0, frame.x1)
    step.set_position((frame.x0, under.step_bottom, frame.width, frame.y1 - under.step_bottom))
    reference = step.plot([], [], "k--", lw=0.9, label="reference")[0]
    sim = step.plot([], [], color="#ff7f0e", lw=1.4, label="sim q − q0")[0]
    model = step.plot([], [], color="#1f77b4", ls=":", lw=1.4, label="model")[0]
    step.set_xlabel("time [s]")
    step.set_ylabel("angle from q0 [deg]")
    step_heading = heading(step, "")
    # A diverging model's step needs an offset ("1e11") over the axes: at their top right, the
    # heading is at the top left.
    step.yaxis.set_offset_position("right")
    # Under the axes, where no curve crosses it: it stays in the blitted background.
    step.legend(loc="upper left", bbox_to_anchor=(under.left, under.legend_top), ncol=3, fontsize=7,
                bbox_transform=figure.transFigure, frameon=False, borderaxespad=0.0,
                handlelength=1.8, columnspacing=1.2)  # fmt: skip
    table = MetricsTable.build(step, METRIC_LABELS, under.left, under.table_top)
    report = _Report(figure, axes, bode, bode_heading, reference, sim, model, step_heading,
                     table, BlittedFigure(figure, []))  # fmt: skip
    report.blitted.changing = report.changing()
    report.blitted.set_animated(True)
    register_blitter(figure, report.blitted)
    return report


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """The open-loop Bode chart with its margins, beside the step on the sim (model dashed).

    A figure drawn by this function before is updated in place (fast); any other is rebuilt.
    """
    report = figure_state(figure).get("frequency_response_report")
    if report is None or not report.is_current():
        report = figure_state(figure)["frequency_response_report"] = _build(figure)
    p, m = run.params, run.metrics
    margins = m.margins
    report.bode.update(p, m.chirp.estimate)
    report.bode_heading.set_text(
        f"PM {margins.phase_margin_deg:.1f}° @ {margins.gain_crossover_hz:.3g} Hz, "
        f"GM {margins.gain_margin_db:.1f} dB @ {margins.phase_crossover_hz:.3g} Hz"
    )
    report.step_heading.set_text(f"step of {math.degrees(p.step_rad):.2g}° on the sim")
    limits = _show_step(report, run)
    report.table.show(_metric_values(run))
    report.blitted.view = (report.bode.view, report.step_heading.get_text(), limits)


def _show_step(report: _Report, run: LessonRun[Params, Metrics]) -> tuple[float, ...]:
    """The step on the sim and the model's, on limits rounded out to the tick spacing; returns
    the limits."""
    p, trace = run.params, run.result.trace
    q0 = p.operating_angle_rad
    t = trace.t_s
    reference, sim = np.degrees(trace.q_ref[:, 0] - q0), np.degrees(trace.q[:, 0] - q0)
    after = t >= STEP_TIME_S
    n_after = int(np.count_nonzero(after))
    model = np.degrees(model_step(p, n_after)) if n_after else np.zeros(0)
    report.reference.set_data(t, reference)
    report.sim.set_data(t, sim)
    report.model.set_data(t[after], model)
    start, end = (float(t[0]), float(t[-1])) if len(t) else (0.0, 1.0)
    pad = 0.05 * max(end - start, 1e-3)  # as autoscaling pads time
    low, high = step_limits(np.concatenate([reference, sim, model]), math.degrees(p.step_rad))
    step = report.axes["step"]
    step.set_xlim(start - pad, end + pad)
    step.set_ylim(low, high)
    return start - pad, end + pad, low, high


def step_limits(values_deg: np.ndarray, step_deg: float) -> tuple[float, float]:
    """From −0.25 to 2 steps (an overshoot up to 100 % fits), widened by half steps to fit
    the finite ``values_deg`` with a margin: one scale for most slider settings, so the view
    (and the blitted background) stays, and overshoots compare at a glance."""
    unit = 0.5 * abs(step_deg) if step_deg else 1.0
    low, high = -0.5 * unit, 4.0 * unit
    finite = values_deg[np.isfinite(values_deg)]
    if finite.size:
        data_low, data_high = float(finite.min()), float(finite.max())
        pad = 0.05 * (data_high - data_low)
        if data_low - pad < low:
            low = unit * math.floor((data_low - pad) / unit)
        if data_high + pad > high:
            high = unit * math.ceil((data_high + pad) / unit)
    return low, high


def _metric_values(run: LessonRun[Params, Metrics]) -> list[str]:
    """The values of the METRIC_LABELS rows."""
    m = run.metrics
    margins, step_metrics = m.margins, m.step
    passed = all(c.passed for c in run.challenges)
    return [
        f"sim {step_metrics.overshoot_pct:.1f} %  model {m.model_overshoot_pct:.1f} %",
        f"{settling_text(step_metrics, '.2f')}{settled_note(step_metrics)}",
        f"{margins.bandwidth_hz:.2f} Hz (−3 dB of T)",
        f"{margins.gain_crossover_hz:.2f} Hz",
        "stable" if margins.stable else "UNSTABLE",
        "PASSED" if passed else "not yet",
    ]
