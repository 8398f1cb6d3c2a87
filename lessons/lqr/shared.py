"""What the two LQR lessons share: the design (Riccati gain, reference gain, linear model),
its report, the live retargeting, and the drawing helpers of both reports."""

from __future__ import annotations

import functools
import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, cast

import matplotlib as mpl
import mujoco
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.ticker import MaxNLocator
from numpy.typing import ArrayLike, NDArray

from lab.controllers.state_feedback import StateFeedback
from lab.lesson import LessonRun
from lab.linearization import LinearModel, linearize
from lab.plots.pole_map import PoleMap, rounded_out
from lab.plots.render import BlittedFigure, register_blitter, scaled_layout
from lab.sim.assets import load_model
from lab.sim.disturbances import Push
from lab.sim.divergence import DivergenceLimits
from lab.sim.reference import StepReference, is_step_to
from lab.sim.simulation import Simulation, SimulationConfig
from lab.sim.trace import Trace
from lab.state_feedback_design import LqrDesign, lqr, reference_gain
from lessons.lqr.titles import TITLE_FONT_PT, Fits, fits_in, text_width_px, wrapped

FloatArray = NDArray[np.float64]

MODEL_FILE = "joint.xml"
ARM_MODEL_FILE = "arm2.xml"
#: The reference steps at this time [s]; the arm rests at q0 before.
STEP_TIME_S = 0.1
#: A joint a full turn away from its reference has lost control (it swings over the top).
LOST_CONTROL = DivergenceLimits(max_abs_error_rad=2 * math.pi)
#: The trade-off curve scales Q/R by 10^k for these k (0 is the current design).
TRADE_OFF_DECADES = tuple(np.linspace(-2.0, 2.0, 9).tolist())


# -- the design shared by both lessons ---------------------------------------------------------


@dataclass(frozen=True)
class Design:
    """An LQR design about an operating point. n joints, 2n states, m = n motors.

    Attributes:
        plant: The arm linearised about (q0, τ0).
        Q: State weight ``diag(Q_angle·I, Q_velocity·I)``, shape (2n, 2n) [1/rad², s²/rad²].
        R: Torque weight ``R_torque·I``, shape (m, m) [1/(N·m)²].
        lqr: K = R⁻¹BᵀP, P and eig(A − B K).
        reference_gain: N̄, shape (m, n).
    """

    plant: LinearModel
    Q: FloatArray
    R: FloatArray
    lqr: LqrDesign
    reference_gain: FloatArray

    def controller(self, dt_s: float) -> StateFeedback:
        """``τ = τ0 − K (x − x0) + N̄ (r − q0)``, run every ``dt_s`` [s]."""
        plant = self.plant
        return StateFeedback(self.lqr.K, self.reference_gain, plant.q0, plant.tau0, dt_s)


def design_lqr(
    model: mujoco.MjModel,
    q0_rad: ArrayLike,
    log10_q_angle: float,
    log10_q_velocity: float,
    log10_r_torque: float,
) -> Design:
    """Linearise ``model`` at rest at ``q0_rad`` and solve LQR with the weights 10^value.

    Cached on the model and the arguments: a run builds its controller, measures and draws
    from one design, and a slider that changes no weight (noise, step, torque limit) keeps it.
    Its arrays are read only, since every caller shares them.
    """
    q0 = tuple(float(q) for q in np.atleast_1d(np.asarray(q0_rad, dtype=float)))
    return _design_lqr(model, q0, log10_q_angle, log10_q_velocity, log10_r_torque)


@functools.lru_cache(maxsize=16)
def _design_lqr(
    model: mujoco.MjModel,
    q0_rad: tuple[float, ...],
    log10_q_angle: float,
    log10_q_velocity: float,
    log10_r_torque: float,
) -> Design:
    plant = linearize(model, q0_rad[0] if len(q0_rad) == 1 else list(q0_rad))
    n = plant.n_states // 2
    Q = np.diag([10.0**log10_q_angle] * n + [10.0**log10_q_velocity] * n)
    R = 10.0**log10_r_torque * np.eye(plant.n_inputs)
    design = lqr(plant.A, plant.B, Q, R)
    N = reference_gain(plant.A, plant.B, plant.C, design.K)
    for shared in (Q, R, design.K, design.P, design.closed_loop_poles, N):
        shared.setflags(write=False)
    return Design(plant, Q, R, design, N)


@functools.cache
def asset_model(file_name: str) -> mujoco.MjModel:
    """A shipped model, compiled once (read only: linearising and simulating copy it)."""
    return load_model(file_name)


def _matrix_list(matrix: ArrayLike) -> list[list[float]]:
    return [[float(value) for value in row] for row in np.atleast_2d(matrix)]


def _pole_list(poles: ArrayLike) -> list[list[float]]:
    """Poles as JSON-ready ``[re, im]`` pairs [rad/s]."""
    return [[float(p.real), float(p.imag)] for p in np.asarray(poles, dtype=complex)]


def integral(values: FloatArray, t_s: FloatArray) -> float:
    """Trapezoid-rule integral over the samples (0 for fewer than two)."""
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(t_s)))


class DesignReport(NamedTuple):
    """A design as JSON-ready lists (the metrics both lessons start with)."""

    K: list[list[float]]
    reference_gain: list[list[float]]
    closed_loop_poles: list[list[float]]
    open_loop_poles: list[list[float]]


def design_report(design: Design) -> DesignReport:
    return DesignReport(
        K=_matrix_list(design.lqr.K),
        reference_gain=_matrix_list(design.reference_gain),
        closed_loop_poles=_pole_list(design.lqr.closed_loop_poles),
        open_loop_poles=_pole_list(np.sort_complex(np.linalg.eigvals(design.plant.A))),
    )


def _retarget(simulation: Simulation, target: FloatArray) -> None:
    """Step the reference from where it is now to ``target`` (nothing if it is there)."""
    reference = simulation.reference
    if not is_step_to(reference, target):
        now = simulation.time_s
        simulation.reference = StepReference(reference.position_rad(now), target, now)


def apply_design(
    simulation: Simulation, design: Design, config: SimulationConfig, stepped: FloatArray
) -> None:
    """Swap in a new design and plant config live; keep the reference's side of the step.

    The law is static, so a new controller is bumpless. If the reference sat at the old q0
    it moves to the new q0, otherwise to the new stepped target; a reset starts at the new q0.
    """
    old = simulation.controller
    assert isinstance(old, StateFeedback), "this lesson's controller is state feedback"
    base = np.array(design.plant.q0)
    at_base = is_step_to(simulation.reference, old.q0)
    simulation.controller = design.controller(simulation.dt_s)
    simulation.config = config
    simulation.initial_q_rad = base.copy()
    _retarget(simulation, base if at_base else stepped)


def toggle_reference(simulation: Simulation, base: FloatArray, stepped: FloatArray) -> None:
    """Step the reference between ``base`` and ``stepped``."""
    now = simulation.time_s
    current = simulation.reference.position_rad(now)
    destination = base if np.array_equal(current, stepped) else stepped
    simulation.reference = StepReference(current, destination, now)


def live_pushes(simulation: Simulation, scheduled_time_s: float | None) -> tuple[Push, ...]:
    """Pushes the browser's push button added (not the lesson's scheduled one)."""
    return tuple(
        d
        for d in simulation.config.disturbances
        if isinstance(d, Push) and d.time_s != scheduled_time_s
    )


# -- drawing ----------------------------------------------------------------------------------------
# Both reports are on the slider-to-plot path: their artists are built once per figure and then
# only updated, and the figure is blitted (lab.plots.render.BlittedFigure). Axes, ticks, static
# titles and the pole map's grid are the background, drawn once per view; curves, pole markers,
# titles with numbers and the legends inside the data areas (drawn over the curves, as in a full
# draw) change. Text dominates matplotlib's draw time, so the reports keep it short: one title
# line per panel, few ticks, small legends, and a fixed layout (constrained layout re-measures
# every text).

ANGLE_COLORS = ("#ff7f0e", "#9467bd")
TORQUE_COLORS = ("black", "#8c564b")
CURRENT_COLOR = "#d62728"
POLE_MAP_ZETAS = (0.5, 0.7)
#: The angle views are at least this tall [deg] (a run that barely moves).
MIN_ANGLE_SPAN_DEG = 1.0


#: How much of the figure's height [fraction, at text scale 1] one more line of the figure's
#: title takes: 8 pt at 1.2 line spacing on the 5 in figure, and a little air.
TITLE_LINE_FRACTION = 0.03
#: The top row's (the pole map sub-figure's) share of the figure's height.
_TOP_ROW_SHARE = 0.5


def report_layout(figure: Figure, title_lines: int = 1) -> tuple[Axes, Axes, Figure, Axes]:
    """Angle and torque on the left; a pole-map sub-figure and a fourth axes on the right;
    above them room for the figure's title on ``title_lines`` lines and the panels' titles on
    up to two."""
    figure.clear()
    figure.set_layout_engine(None)
    top = 0.9 - TITLE_LINE_FRACTION * (title_lines - 1)
    layout = scaled_layout(
        figure, left=0.08, right=0.98, top=top, bottom=0.09, hspace=0.3, wspace=0.25
    )
    grid = figure.add_gridspec(2, 2, width_ratios=(1.3, 1.0), **layout)
    angle_axes = figure.add_subplot(grid[0, 0])
    torque_axes = figure.add_subplot(grid[1, 0], sharex=angle_axes)
    angle_axes.tick_params(labelbottom=False)
    # A SubFigure has the same drawing interface as a Figure.
    poles = cast(Figure, figure.add_subfigure(grid[0, 1]))
    other_axes = figure.add_subplot(grid[1, 1])
    for axes in (angle_axes, torque_axes, other_axes):
        axes.yaxis.set_major_locator(MaxNLocator(4))
        axes.grid(True, alpha=0.3)
    return angle_axes, torque_axes, poles, other_axes


def panel_title(axes: Axes, text: str) -> Text:
    return axes.set_title(text, fontsize=TITLE_FONT_PT, loc="left")


@dataclass
class ReportPanels:
    """The artists both LQR reports share, built once per figure by :func:`build_panels`.

    Attributes:
        angle_axes, torque_axes, other_axes: The step, the torque, and the lesson's own panel.
        pole_map: The open- and closed-loop poles (top right).
        gain_title: The figure's title line (K and the weights).
        torques: One line per motor.
        limits: The dotted ±torque limit.
        torque_legend: The motors' legend (inside the data area), if more than one motor.
        locus: The closed-loop poles as Q/R is scaled, if the lesson shows them.
        title_lines: The lines the figure's title takes (:func:`gain_title`).
    """

    angle_axes: Axes
    torque_axes: Axes
    other_axes: Axes
    pole_map: PoleMap
    gain_title: Text
    torques: list[Line2D]
    limits: tuple[Line2D, Line2D]
    torque_legend: Legend | None
    locus: Line2D | None
    title_lines: int

    def is_on(self, figure: Figure) -> bool:
        """Still drawn on ``figure`` (not cleared since)."""
        return self.angle_axes in figure.axes and self.pole_map.axes in figure.axes

    def step_fits(self) -> Fits:
        """A line of the angle panel's title fits: it may run on over the gap to the pole map,
        up to the map's frame or its y tick labels beside the title (the view's, as now)."""
        figure = self.figure()
        poles = self.pole_map.axes
        poles.apply_aspect()  # its box as drawn: the equal aspect shrinks it
        box, angle_box = poles.get_window_extent(), self.angle_axes.get_window_extent()
        tick_font = mpl.rcParams["ytick.labelsize"]
        half_line_px = 0.6 * FontProperties(size=tick_font).get_size_in_points() * figure.dpi / 72
        low, high = poles.get_ylim()
        ticks = [tick for tick in poles.yaxis.get_majorticklocs() if low <= tick <= high]
        labels = poles.yaxis.get_major_formatter().format_ticks(ticks)
        # The title sits above the angle axes: only tick labels that reach up there are beside it.
        beside = [
            label
            for tick, label in zip(ticks, labels, strict=True)
            if poles.transData.transform((0.0, tick))[1] + half_line_px > angle_box.y1
        ]
        tick_px = max((text_width_px(figure, label, tick_font) for label in beside), default=0.0)
        # A tick label ends a tick length and its pad left of the frame; then about a space.
        offset_pt = (_TICK_OFFSET_PT if beside else 0.0) + _TITLE_GAP_EM * TITLE_FONT_PT
        right_px = box.x0 - tick_px - offset_pt * figure.dpi / 72.0
        return fits_in(figure, right_px - angle_box.x0)

    def other_fits(self) -> Fits:
        """A line of the fourth panel's title fits: it may run on to the figure's edge."""
        figure = self.figure()
        room_px = (1.0 - _EDGE_GAP) * figure.bbox.width - self.other_axes.get_window_extent().x0
        return fits_in(figure, room_px)

    def figure(self) -> Figure:
        figure = self.angle_axes.get_figure(root=True)
        assert isinstance(figure, Figure)
        return figure

    def changing(self) -> list[Artist]:
        """The shared artists a new run changes (a lesson adds its own)."""
        legend = [self.torque_legend] if self.torque_legend is not None else []
        locus = [self.locus] if self.locus is not None else []
        poles = [*locus, *self.pole_map.changing]
        return [self.gain_title, *self.torques, *self.limits, *legend, *poles]


def build_panels(figure: Figure, torque_names: Sequence[str], locus: bool = False) -> ReportPanels:
    """Clear ``figure`` and lay out both reports' panels; ``locus``: a line for the closed-loop
    poles as Q/R is scaled."""
    lines = gain_title_lines(figure, len(torque_names))
    angle_axes, torque_axes, poles_figure, other_axes = report_layout(figure, lines)
    poles_axes = poles_figure.add_subplot()
    # The sub-figure fills its grid cell's share of the figure, the grid's margins aside: its
    # own top margin holds the figure's title too, and all its margins grow with the text scale.
    top = 0.86 - TITLE_LINE_FRACTION * (lines - 1) / _TOP_ROW_SHARE
    poles_figure.subplots_adjust(**scaled_layout(figure, left=0.1, right=0.62, top=top, bottom=0.1))
    # Two ωn circles (at round values inside the rounded-out extent, so they change with it
    # only): in a quarter of the figure more labels would run into each other.
    pole_map = PoleMap(poles_axes, ("open loop", "closed loop"), zetas=POLE_MAP_ZETAS, circles=3)
    locus_line = None
    if locus:
        (locus_line,) = poles_axes.plot(
            [],
            [],
            linestyle="none",
            marker=".",
            markersize=3,
            color="0.5",
            label="Q/R × 10^k",
            zorder=2,
        )
    panel_title(poles_axes, "poles [rad/s]")
    pole_map.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, frameon=False)
    torques = [
        torque_axes.plot([], [], color=TORQUE_COLORS[j], linewidth=1.2, label=name)[0]
        for j, name in enumerate(torque_names)
    ]
    limits = (
        torque_axes.axhline(0.0, color="0.5", linestyle=":", linewidth=1.0),
        torque_axes.axhline(0.0, color="0.5", linestyle=":", linewidth=1.0),
    )
    torque_axes.set_ylabel("torque [N·m]", fontsize=8)
    torque_axes.set_xlabel("time [s]", fontsize=8)
    torque_legend = None
    if len(torque_names) > 1:
        torque_legend = torque_axes.legend(
            loc="center right", fontsize=7, frameon=False, ncol=len(torque_names)
        )
    title = figure.suptitle("", fontsize=TITLE_FONT_PT, x=0.01, y=0.995, ha="left")

    return ReportPanels(
        angle_axes,
        torque_axes,
        other_axes,
        pole_map,
        title,
        torques,
        limits,
        torque_legend,
        locus_line,
        lines,
    )


def time_view(t_s: FloatArray) -> tuple[float, float]:
    """The samples' time span with matplotlib's usual 5 % margins [s]."""
    if t_s.size == 0:
        return -0.05, 1.05
    start, end = float(t_s[0]), max(float(t_s[-1]), float(t_s[0]) + 1e-3)
    margin = 0.05 * (end - start)
    return start - margin, end + margin


def show_poles(panels: ReportPanels, design: Design) -> Hashable:
    """Open- and closed-loop poles (the locus, if any, is the lesson's); returns the view."""
    open_loop = np.linalg.eigvals(design.plant.A)
    closed_loop = design.lqr.closed_loop_poles
    panels.pole_map.update({"open loop": open_loop, "closed loop": closed_loop})
    return panels.pole_map.view


def show_torque(panels: ReportPanels, trace: Trace, limit_nm: float) -> Hashable:
    """The motor torques; a limit near them is drawn dotted. Returns the view."""
    axes = panels.torque_axes
    for j, line in enumerate(panels.torques):
        line.set_data(trace.t_s, trace.tau[:, j])
    tau = trace.tau if len(trace) else np.zeros((1, 1))
    low, high = min(0.0, float(tau.min())), max(0.0, float(tau.max()))
    shown = [sign * limit_nm for sign, end in ((1, high), (-1, low)) if limit_nm <= 1.5 * abs(end)]
    for sign, line in zip((1, -1), panels.limits, strict=True):
        line.set_ydata([sign * limit_nm] * 2)
        line.set_visible(sign * limit_nm in shown)
    low, high = min(low, *shown, 0.0), max(high, *shown, 0.0)
    pad = 0.1 * max(high - low, 0.1)
    view = rounded_out(low - pad, high + pad)
    axes.set_ylim(*view)
    title = f"motor torque (dotted: its ±{limit_nm:g} N·m limit)" if shown else "motor torque"
    panel_title(axes, title)
    return view, title


def step_title(step: str, run: LessonRun[Any, Any], fits: Fits) -> str:
    """The angle panel's title: what the step did, then the challenges passed, on lines that
    ``fits`` (:meth:`ReportPanels.step_fits`: longer would run into the pole map)."""
    return wrapped(step, fits, then=challenges_line(run))


def challenges_line(run: LessonRun[Any, Any]) -> str:
    passed = sum(c.passed for c in run.challenges)
    diverged = "  DIVERGED" if run.diverged else ""
    return f"challenges {passed}/{len(run.challenges)}{diverged}"


def gain_title(K: Sequence[Sequence[float]], params: Any, lines: int = 1) -> str:
    """The figure's title: the gain and the weights it is from, on one line or (``lines`` 2)
    the weights on a second."""
    gain, weights = _gain_title_parts(
        K, params.log10_q_angle, params.log10_q_velocity, params.log10_r_torque
    )
    return f"{gain}  from  {weights}" if lines == 1 else f"{gain}\nfrom  {weights}"


#: The longest gain and weight exponent a title shows (``.3g`` of a gain; a slider's step 0.1).
_WIDEST_GAIN, _WIDEST_EXPONENT = -1.23e4, -0.7
#: The figure's title keeps this far from the right edge [fraction of the figure's width]; it
#: starts 0.01 from the left. A panel's title keeps as far from the edge.
_EDGE_GAP = 0.01
#: A y tick label ends this far left of its axes [pt]: matplotlib's tick length and pad.
_TICK_OFFSET_PT = 3.5 + 3.5
#: A title keeps this far from a tick label [em of the title's font]: about a space.
_TITLE_GAP_EM = 0.3


def gain_title_lines(figure: Figure, joints: int) -> int:
    """1 if the widest gain title of ``joints`` joints (their K is joints × 2·joints) fits on
    one line across ``figure``, else 2 (a figure keeps its title's line count: its layout
    leaves room for them)."""
    widest = [[_WIDEST_GAIN] * 2 * joints] * joints
    gain, weights = _gain_title_parts(widest, *[_WIDEST_EXPONENT] * 3)
    room_px = (1.0 - 0.01 - _EDGE_GAP) * figure.bbox.width
    return 1 if fits_in(figure, room_px)(f"{gain}  from  {weights}") else 2


def _gain_title_parts(
    K: Sequence[Sequence[float]], log10_q_angle: float, log10_q_velocity: float, log10_r: float
) -> tuple[str, str]:
    rows = "; ".join(", ".join(f"{k:.3g}" for k in row) for row in K)
    weights = (
        f"Q_angle = 10^{log10_q_angle:g} /rad², Q_velocity = 10^{log10_q_velocity:g} s²/rad², "
        f"R_torque = 10^{log10_r:g} /(N·m)²"
    )
    return f"K = [{rows}]", weights


def blitted(figure: Figure, changing: Sequence[Artist]) -> BlittedFigure:
    """A :class:`BlittedFigure` for ``changing``, registered as the figure's blitter."""
    blitter = BlittedFigure(figure, changing)
    register_blitter(figure, blitter)
    return blitter
