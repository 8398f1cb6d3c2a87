"""LQR on the 2-link arm: one 2 × 4 gain holds both joints and rejects a push (the narrative is
the LQR lesson's, see :mod:`lessons.lqr`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import NamedTuple

import mujoco
import numpy as np
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.text import Text

from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.lesson import Challenge, Lesson, LessonRun, joint_step_keys
from lab.parameters import slider
from lab.plots.pole_map import rounded_view
from lab.plots.render import BlittedFigure, figure_state
from lab.plots.step_response import settled_note, settling_text, value_text
from lab.pushes import JointPush
from lab.results import flattened
from lab.sim.disturbances import Push
from lab.sim.reference import StepReference
from lab.sim.simulation import Simulation, SimulationConfig, SimulationResult
from lab.sim.trace import Trace
from lessons.lqr import NARRATIVE
from lessons.lqr.shared import (
    ANGLE_COLORS,
    ARM_MODEL_FILE,
    CURRENT_COLOR,
    LOST_CONTROL,
    MIN_ANGLE_SPAN_DEG,
    STEP_TIME_S,
    Design,
    DesignReport,
    FloatArray,
    ReportPanels,
    apply_design,
    asset_model,
    blitted,
    build_panels,
    design_lqr,
    design_report,
    gain_title,
    live_pushes,
    panel_title,
    show_poles,
    show_torque,
    step_title,
    time_view,
    toggle_reference,
)
from lessons.lqr.titles import wrapped

# -- the 2-link arm: holding an operating point against a push -------------------------------------

#: The scheduled push on the shoulder starts at this time [s] and lasts PUSH_DURATION_S.
PUSH_TIME_S = 1.5
PUSH_DURATION_S = 0.05
#: The arm has recovered once every joint is back within this of where it was before the push.
RECOVERY_BAND_RAD = 0.002
#: With the default parameters no joint moves further than this after the push [rad] …
HOLD_BOUND_RAD = 0.03
#: … and the arm has recovered within this long after the push starts [s].
RECOVERY_TIME_BOUND_S = 0.8
#: The position before the push is averaged over this long [s].
BEFORE_PUSH_WINDOW_S = 0.1
JOINT_NAMES = ("shoulder", "elbow")


@dataclass(frozen=True)
class ArmParams:
    """The 2-link LQR lesson's parameters (the public headless interface)."""

    shoulder_q0_rad: float = slider(
        0.6,
        low=-3.1,
        high=3.1,
        step=0.05,
        unit="rad",
        label="shoulder q0",
        help="Shoulder angle held and linearised about (0 hangs down)",
        group="Operating point",
    )
    elbow_q0_rad: float = slider(
        0.8,
        low=-3.1,
        high=3.1,
        step=0.05,
        unit="rad",
        label="elbow q0",
        help="Elbow angle held and linearised about (0 is straight)",
        group="Operating point",
    )
    log10_q_angle: float = slider(
        3.0,
        low=-1.0,
        high=5.0,
        step=0.1,
        unit="log10(1/rad²)",
        label="log10 Q_angle",
        help="Price of each joint's angle error: Q_angle = 10^value per rad²; 3 ↔ 0.03 rad",
        group="LQR weights",
    )
    log10_q_velocity: float = slider(
        0.0,
        low=-3.0,
        high=3.0,
        step=0.1,
        unit="log10(s²/rad²)",
        label="log10 Q_velocity",
        help="Price of each joint's speed: Q_velocity = 10^value s²/rad²; 0 ↔ 1 rad/s",
        group="LQR weights",
    )
    log10_r_torque: float = slider(
        0.0,
        low=-4.0,
        high=2.0,
        step=0.1,
        unit="log10(1/(N·m)²)",
        label="log10 R_torque",
        help="Price of each motor's torque: R_torque = 10^value per (N·m)²; 0 ↔ 1 N·m",
        group="LQR weights",
    )
    step_rad: float = slider(
        0.1,
        low=-0.5,
        high=0.5,
        step=0.01,
        unit="rad",
        label="shoulder step",
        help=f"The shoulder's reference steps by this at {STEP_TIME_S:g} s (the elbow's stays)",
        group="Operating point",
    )
    push_torque_nm: float = slider(
        5.0,
        low=-20.0,
        high=20.0,
        step=0.5,
        unit="N·m",
        label="push torque",
        help=f"A {PUSH_DURATION_S * 1000:.0f} ms push on the shoulder at {PUSH_TIME_S:g} s (0 = none)",
        group="Disturbances",
    )
    torque_limit_nm: float = slider(
        40.0,
        low=1.0,
        high=40.0,
        step=0.5,
        unit="N·m",
        label="torque limit",
        help="Saturation of each motor (the LQR design does not know it)",
        group="Plant",
    )
    noise_std_rad: float = slider(
        0.0,
        low=0.0,
        high=0.01,
        step=0.0005,
        unit="rad",
        label="sensor noise σ",
        help="Standard deviation of each angle's noise",
        group="Plant",
    )


@dataclass(frozen=True)
class ArmMetrics:
    """The design, the shoulder's step, and the push (deviations from the pre-push position).

    Attributes:
        design: K (2 × 4 [N·m/rad | N·m·s/rad], columns (q1, q2, q̇1, q̇2)), N̄ (2 × 2
            [N·m/rad]) and the poles as [re, im] [rad/s] (in the JSON: its keys at the top level).
        step: The shoulder's step, up to the push; its peak input is over both motors (in the
            JSON: the step keys).
        elbow_step_deviation_rad: Largest |elbow − elbow q0| during the step (the coupling).
        push: What the push did (in the JSON: its keys at the top level).
    """

    design: DesignReport = field(metadata=flattened())
    step: StepMetrics = field(metadata=joint_step_keys())
    elbow_step_deviation_rad: float
    push: PushResponse = field(metadata=flattened())


def arm_design(model: mujoco.MjModel, params: ArmParams) -> Design:
    """The LQR design the parameters describe, about (shoulder q0, elbow q0)."""
    q0 = [params.shoulder_q0_rad, params.elbow_q0_rad]
    return design_lqr(
        model, q0, params.log10_q_angle, params.log10_q_velocity, params.log10_r_torque
    )


def _arm_targets(params: ArmParams) -> tuple[FloatArray, FloatArray]:
    base = np.array([params.shoulder_q0_rad, params.elbow_q0_rad])
    return base, base + np.array([params.step_rad, 0.0])


def arm_config_of(params: ArmParams) -> SimulationConfig:
    push = Push(PUSH_TIME_S, params.push_torque_nm, PUSH_DURATION_S, joint=0)
    return SimulationConfig(
        torque_limit_nm=params.torque_limit_nm,
        noise_std_rad=params.noise_std_rad,
        disturbances=(push,) if params.push_torque_nm != 0 else (),
        limits=LOST_CONTROL,
    )


def build_arm_simulation(model: mujoco.MjModel, params: ArmParams) -> Simulation:
    """The arm at rest at q0; the shoulder's reference steps at STEP_TIME_S, the push follows."""
    config = arm_config_of(params)
    controller = arm_design(model, params).controller(1.0 / config.control_rate_hz)
    base, stepped = _arm_targets(params)
    reference = StepReference(base, stepped, STEP_TIME_S)
    return Simulation(model, controller, reference, config, initial_q_rad=base)


def apply_arm_params(simulation: Simulation, params: ArmParams) -> None:
    """Change a live simulation in place (as :func:`apply_params`); the scheduled push takes the
    new size, pushes from the browser's button are kept."""
    scheduled = arm_config_of(params)
    pushes = scheduled.disturbances + live_pushes(simulation, PUSH_TIME_S)
    config = dataclasses.replace(scheduled, disturbances=pushes)
    design = arm_design(simulation.nominal_model, params)
    apply_design(simulation, design, config, _arm_targets(params)[1])


def toggle_arm_step(simulation: Simulation, params: ArmParams) -> None:
    """The "new step" button: step the shoulder between q0 and q0 + step."""
    toggle_reference(simulation, *_arm_targets(params))


def recovery_time(t_s: FloatArray, deviation: FloatArray, band: float) -> float:
    """Time from ``t_s[0]`` until every column of ``deviation`` stays within ±band [s].

    0 if it never left the band; NaN if it is still outside at the last sample.
    """
    outside = np.any(np.abs(deviation) > band, axis=1)
    if not outside.any():
        return 0.0
    settled = outside.size - int(np.argmax(outside[::-1]))
    return float(t_s[settled] - t_s[0]) if settled < t_s.size else math.nan


class PushResponse(NamedTuple):
    """What the push did, measured from the position and torque just before it.

    Attributes:
        shoulder_peak_deviation_rad, elbow_peak_deviation_rad: Largest |q − q_before| [rad].
        recovery_time_s: Until every joint stays within RECOVERY_BAND_RAD [s].
        push_extra_torque_nm: Largest |τ − τ_before| of either motor [N·m].
    """

    shoulder_peak_deviation_rad: float
    elbow_peak_deviation_rad: float
    recovery_time_s: float
    push_extra_torque_nm: float


def push_response(params: ArmParams, trace: Trace) -> PushResponse:
    """The push's effect (NaN if there is none, or the run ended before it)."""
    before = (trace.t_s >= PUSH_TIME_S - BEFORE_PUSH_WINDOW_S) & (trace.t_s < PUSH_TIME_S)
    after = trace.t_s >= PUSH_TIME_S
    if params.push_torque_nm == 0 or np.count_nonzero(after) < 10 or not before.any():
        return PushResponse(math.nan, math.nan, math.nan, math.nan)
    deviation = trace.q[after] - trace.q[before].mean(axis=0)
    extra = trace.tau[after] - trace.tau[before].mean(axis=0)
    peak = np.max(np.abs(deviation), axis=0)
    return PushResponse(
        shoulder_peak_deviation_rad=float(peak[0]),
        elbow_peak_deviation_rad=float(peak[1]),
        recovery_time_s=recovery_time(trace.t_s[after], deviation, RECOVERY_BAND_RAD),
        push_extra_torque_nm=float(np.max(np.abs(extra))),
    )


def measure_arm(params: ArmParams, result: SimulationResult) -> ArmMetrics:
    """The design, the shoulder's step up to the push, and the push response."""
    design = arm_design(asset_model(ARM_MODEL_FILE), params)
    trace = result.trace
    window = (trace.t_s >= STEP_TIME_S) & (trace.t_s < PUSH_TIME_S)
    step, elbow = StepMetrics.not_measured(), math.nan
    if not result.diverged and np.count_nonzero(window) >= 10:
        t, q, tau = trace.t_s[window], trace.q[window], trace.tau[window]
        target, start = params.shoulder_q0_rad + params.step_rad, params.shoulder_q0_rad
        step = step_metrics(t, q[:, 0], target, u=tau, step_time_s=STEP_TIME_S, y_initial=start)
        elbow = float(np.max(np.abs(q[:, 1] - params.elbow_q0_rad)))
    push = PushResponse(*(math.nan,) * 4) if result.diverged else push_response(params, trace)
    return ArmMetrics(design_report(design), step, elbow, push)


#: The challenges need a push at least this big [N·m].
CHALLENGE_PUSH_NM = 5.0
STIFF_BOUND_RAD = 0.01
QUICK_RECOVERY_S = 0.3
QUICK_EXTRA_TORQUE_NM = 4.0


def _stiff_hold(params: ArmParams, metrics: ArmMetrics) -> bool:
    return (
        abs(params.push_torque_nm) >= CHALLENGE_PUSH_NM
        and params.torque_limit_nm <= 20.0
        and metrics.push.shoulder_peak_deviation_rad < STIFF_BOUND_RAD
        and metrics.push.elbow_peak_deviation_rad < STIFF_BOUND_RAD
    )


def _quick_recovery(params: ArmParams, metrics: ArmMetrics) -> bool:
    return (
        abs(params.push_torque_nm) >= CHALLENGE_PUSH_NM
        and metrics.push.recovery_time_s < QUICK_RECOVERY_S
        and metrics.push.push_extra_torque_nm < QUICK_EXTRA_TORQUE_NM
    )


ARM_CHALLENGES = (
    Challenge(
        "stiff_hold",
        "Stiff on small motors",
        f"with the torque limit ≤ 20 N·m, a push of at least {CHALLENGE_PUSH_NM:g} N·m moves "
        f"neither joint {STIFF_BOUND_RAD:g} rad or more",
        _stiff_hold,
    ),
    Challenge(
        "quick_recovery",
        "Quick and gentle recovery",
        f"after a push of at least {CHALLENGE_PUSH_NM:g} N·m both joints are back within "
        f"{RECOVERY_BAND_RAD * 1000:g} mrad in < {QUICK_RECOVERY_S:g} s, and neither motor "
        f"adds more than {QUICK_EXTRA_TORQUE_NM:g} N·m against the push",
        _quick_recovery,
    ),
)


@dataclass
class _Report:
    """The persistent artists of one report figure (the shared panels and this lesson's)."""

    panels: ReportPanels
    references: list[Line2D]
    angles: list[Line2D]
    angle_legend: Legend
    angle_title: Text
    deviations: list[Line2D]
    deviation_legend: Legend
    recovered: Line2D
    push_title: Text
    blitted: BlittedFigure

    def changing(self) -> list[Artist]:
        return [
            *(line for pair in zip(self.references, self.angles, strict=True) for line in pair),
            self.angle_legend,
            self.angle_title,
            *self.panels.changing(),
            *self.deviations,
            self.deviation_legend,
            self.recovered,
            self.push_title,
        ]


def _build_report(figure: Figure) -> _Report:
    panels = build_panels(figure, JOINT_NAMES)
    angle_axes, push_axes = panels.angle_axes, panels.other_axes
    references, angles = [], []
    for j, name in enumerate(JOINT_NAMES):
        references += angle_axes.plot(
            [], [], color=ANGLE_COLORS[j], linestyle="--", linewidth=1.0, alpha=0.7
        )
        angles += angle_axes.plot([], [], color=ANGLE_COLORS[j], linewidth=1.5, label=name)
    angle_axes.set_ylabel("q − q0 [deg]", fontsize=8)
    angle_legend = angle_axes.legend(loc="lower right", fontsize=7, frameon=False, ncol=2)
    band = RECOVERY_BAND_RAD * 1e3
    push_axes.axhspan(-band, band, color="#2ca02c", alpha=0.15, linewidth=0)
    deviations = [
        push_axes.plot([], [], color=ANGLE_COLORS[j], linewidth=1.3, label=name)[0]
        for j, name in enumerate(JOINT_NAMES)
    ]
    deviation_legend = push_axes.legend(loc="upper right", fontsize=7, frameon=False)
    recovered = push_axes.axvline(0.0, color="#2ca02c", linewidth=1.0)
    push_axes.axvline(PUSH_TIME_S, color=CURRENT_COLOR, linewidth=1.0, alpha=0.6)
    push_axes.set_ylabel("q − q before [mrad]", fontsize=8)
    push_axes.set_xlabel("time [s]", fontsize=8)
    report = _Report(
        panels,
        references,
        angles,
        angle_legend,
        panel_title(angle_axes, ""),
        deviations,
        deviation_legend,
        recovered,
        panel_title(push_axes, ""),
        blitted(figure, []),
    )
    report.blitted.changing = report.changing()
    report.blitted.set_animated(True)
    return report


def _show_push(report: _Report, trace: Trace, push: PushResponse) -> Hashable:
    """Deviation from the pre-push position around the push [mrad], with the recovery band.
    Returns the view."""
    before = (trace.t_s >= PUSH_TIME_S - BEFORE_PUSH_WINDOW_S) & (trace.t_s < PUSH_TIME_S)
    shown = trace.t_s >= PUSH_TIME_S - BEFORE_PUSH_WINDOW_S
    band = RECOVERY_BAND_RAD * 1e3
    measured = bool(before.any() and shown.any())
    deviation = np.zeros((0, len(JOINT_NAMES)))
    if measured:
        deviation = 1e3 * (trace.q[shown] - trace.q[before].mean(axis=0))
    for j, line in enumerate(report.deviations):
        line.set_data(trace.t_s[shown], deviation[:, j])
    report.deviation_legend.set_visible(measured)
    report.recovered.set_visible(math.isfinite(push.recovery_time_s))
    if math.isfinite(push.recovery_time_s):
        report.recovered.set_xdata([PUSH_TIME_S + push.recovery_time_s] * 2)
    report.push_title.set_text(wrapped(push_title(push), report.panels.other_fits()))
    axes = report.panels.other_axes
    times = time_view(trace.t_s[shown]) if measured else time_view(trace.t_s)
    deviations = rounded_view(np.append(deviation.ravel(), [-band, band]), pad_fraction=0.05)
    axes.set_xlim(*times)
    axes.set_ylim(*deviations)
    return times, deviations


def push_title(push: PushResponse) -> str:
    """The push panel's title: its peaks and recovery, or why there are none (never "nan")."""
    if math.isnan(push.shoulder_peak_deviation_rad):
        return "push: none in this run (push torque 0 N·m, or the run ended first)"
    peaks = 1e3 * np.array([push.shoulder_peak_deviation_rad, push.elbow_peak_deviation_rad])
    title = f"push: peaks {peaks[0]:.1f}, {peaks[1]:.1f} mrad, "
    if math.isnan(push.recovery_time_s):
        band_mrad = 1e3 * RECOVERY_BAND_RAD
        return title + f"not back within ±{band_mrad:g} mrad by the run's end"
    return title + f"back in {push.recovery_time_s:.2f} s"


def draw_arm_report(figure: Figure, run: LessonRun[ArmParams, ArmMetrics]) -> None:
    """Both joints' angles and torques, the pole map, and the push response close up.

    A figure drawn by this function before is updated in place (fast); any other is cleared.
    """
    params, metrics, trace = run.params, run.metrics, run.result.trace
    report = figure_state(figure).get("lqr_arm2_report")
    if report is None or not report.panels.is_on(figure):
        report = figure_state(figure)["lqr_arm2_report"] = _build_report(figure)
    panels = report.panels
    design = arm_design(asset_model(ARM_MODEL_FILE), params)
    base = np.array([params.shoulder_q0_rad, params.elbow_q0_rad])
    shown = []
    for j in range(len(JOINT_NAMES)):
        reference_deg = np.degrees(trace.q_ref[:, j] - base[j])
        angle_deg = np.degrees(trace.q[:, j] - base[j])
        report.references[j].set_data(trace.t_s, reference_deg)
        report.angles[j].set_data(trace.t_s, angle_deg)
        shown += [reference_deg, angle_deg]
    times = time_view(trace.t_s)
    panels.angle_axes.set_xlim(*times)
    angles = rounded_view(np.concatenate(shown), pad_fraction=0.05, min_span=MIN_ANGLE_SPAN_DEG)
    panels.angle_axes.set_ylim(*angles)
    step = (
        f"shoulder step: settling {settling_text(metrics.step, '.3f')}, overshoot "
        f"{value_text(metrics.step.overshoot_pct, '.1f', '%')}{settled_note(metrics.step)}"
    )
    torques = show_torque(panels, trace, params.torque_limit_nm)
    poles = show_poles(panels, design)
    # After the poles: the title may run on up to the pole map's tick labels, as they are now.
    report.angle_title.set_text(step_title(step, run, panels.step_fits()))
    push = _show_push(report, trace, metrics.push)
    panels.gain_title.set_text(gain_title(metrics.design.K, params, panels.title_lines))
    report.blitted.view = (times, angles, torques, poles, push)


LESSON: Lesson[ArmParams, ArmMetrics] = Lesson(
    name="lqr_arm2",
    title="LQR on the 2-link arm",
    summary="One 2 × 4 LQR gain holds both joints of the arm and rejects a push on the shoulder.",
    narrative=NARRATIVE,
    params_type=ArmParams,
    model_file=ARM_MODEL_FILE,
    duration_s=2.5,
    build_simulation=build_arm_simulation,
    apply_params=apply_arm_params,
    measure=measure_arm,
    challenges=ARM_CHALLENGES,
    draw_report=draw_arm_report,
    sweep_metrics=(
        ("shoulder_peak_deviation_rad", "shoulder peak deviation [rad]"),
        ("elbow_peak_deviation_rad", "elbow peak deviation [rad]"),
        ("recovery_time_s", "recovery time [s]"),
        ("push_extra_torque_nm", "peak torque after the push [N·m]"),
    ),
    sweep_parameters=("log10_q_angle", "log10_q_velocity", "log10_r_torque", "push_torque_nm"),
    new_step=toggle_arm_step,
    camera_position=(0.35, -2.0, 1.0),
    camera_look_at=(0.35, 0.0, 0.85),
    push=JointPush(joint=0, arrow_site="ee"),
)
