"""LQR: state feedback chosen by what it costs, and the Q/R trade-off.

## Learning goals
* Design state feedback by **pricing** instead of placing poles: LQR finds the gain K that
  minimises `J = ∫ δxᵀ Q δx + δuᵀ R δu dt`. Q prices state error, R prices torque.
* See that only the **ratio** Q/R sets K (scale both by 10 and K is unchanged), and that
  raising it buys speed with torque: the closed-loop poles move left on the pole map, the
  settling time shortens, the peak torque rises.
* Read the **trade-off curve**: tracking error `∫ e² dt` against effort `∫ (τ − τ∞)² dt` as
  Q/R is scaled by 10^k. Every LQR design lies on its curve. With the velocity weight near
  zero the curve is the best any controller can do on the linear plant: none gets less
  tracking error for the same effort.
* See where the **nonlinear simulation departs** from the linear design (below).

## The equations
About an operating point (q0, τ0), where τ0 cancels gravity, the arm is
`δẋ = A δx + B δu` with `δx = [q − q0, q̇]`, `δu = τ − τ0` (`lab.linearization`, from
MuJoCo's own derivatives). LQR minimises

    J = ∫ δxᵀ Q δx + δuᵀ R δu dt,   Q = diag(Q_angle·I, Q_velocity·I),   R = R_torque·I

and the answer is a constant gain from the Riccati equation:

    Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0,    K = R⁻¹ Bᵀ P,    δu = −K δx + N̄ δr

N̄ = −(C (A − B K)⁻¹ B)⁻¹ makes the linear loop settle on the reference. The closed-loop
poles are eig(A − B K).

**Units.** For J to add like with like, each term is a number: Q_angle is in 1/rad², Q_velocity
in s²/rad², R_torque in 1/(N·m)², and J is in seconds. The sliders hold log10 of each weight
in those units. Bryson's rule reads them: weight = 1/(largest acceptable value)², so
log10 Q_angle = 2 with log10 R_torque = 0 says that 0.1 rad of error is as bad as 1 N·m of
torque. A log10 of a weight only means something in a stated unit, hence the labels.

**The trade-off curve** is computed on the *linear* closed loop, not the simulation: a step of
size s is the initial deviation z0 = [−s, 0] from the new equilibrium, z decays as ż = A_cl z,
and both integrals are quadratic forms `z0ᵀ W z0`, where W solves the Lyapunov equation
`A_clᵀ W + W A_cl + CᵀC = 0` (tracking) or `… + KᵀK = 0` (effort). The curve's 9 designs
(Q/R × 10^k, k = −2 … 2 by 0.5) cost about a millisecond each, where 9 simulated runs would
cost about 0.4 s. The ring is the current design on the curve; the star is this run,
measured on the simulation: how far the star sits from the ring is how far the simulation
departs from the linear design.

## Where the simulation departs from the linear design
* **Gravity is sin q, not a line.** τ0 and N̄ are exact only at q0. A step of s leaves a
  steady-state error of about `m g l (sin(q0 + s) − sin q0 − s cos q0) / (K_q + m g l cos q0)`:
  small for small steps, and smaller as K grows. The curvature of sin q is zero hanging
  down and upright and largest at the horizontal: at q0 = 2.5 rad a +0.2 rad step costs 8 %
  more effort on the simulation than the linear loop predicts (a −0.2 rad step 9 % less);
  at q0 = 3.05 rad both costs agree within 1 %.
* **The motor saturates.** LQR knows no torque limit. When τ hits the limit the response is
  slower than designed and the measured point moves off the linear trade-off curve.
* **Sampling.** The design is continuous; the controller runs at 1 kHz with the torque held
  over each period h = 1 ms. Once poles reach a few hundred rad/s (very high Q/R), h·|s| is
  no longer small and the sampled loop is less damped than designed.
* **Noise.** The angle gain multiplies encoder noise: the torque chatters by about K_q·σ.
* **The 2-link arm** couples its joints through M(q), which changes with the elbow angle, and
  through Coriolis forces at speed. K is designed for M(q0) at rest.

## The single joint (`lqr`)
`I q̈ + b q̇ + m g l sin q = τ`, with I = 0.26 kg·m², b = 0.1 N·m·s/rad, m g l = 4.905 N·m.
The default operating angle q0 = 2.5 rad is above the horizontal, where the joint falls
without control (an open-loop pole in the right half-plane). At 0.1 s the reference steps
from q0 to q0 + step.

What to try:
1. Lower log10 R_torque one unit at a time: K grows, the poles move left, the step settles
   sooner and the torque peak grows. Watch the point slide along the trade-off curve.
2. Raise log10 Q_angle and R_torque by the same amount: K, the poles and the run do not change.
3. Lower the torque limit until the peak hits it: the measured point leaves the curve.
4. Raise log10 Q_velocity to 1: the curve flattens. Past some effort more torque buys no
   tracking, because speed is now expensive too: the slow pole stays near −√(Q_angle/Q_velocity).
5. Step by 0.8 rad: the steady-state error from the linearisation appears. Raise Q/R to
   shrink it, or linearise where sin q is straighter.
6. Step by −0.2 rad instead of +0.2 rad: the linear costs are the same, the simulated ones
   are not. Move q0 to 3.05 rad and the star sits on the ring.

## The 2-link arm (`lqr_arm2`)
One K (2 × 4) holds both joints of `assets/arm2.xml` at (shoulder, elbow) = (0.6, 0.8) rad.
At 0.1 s the shoulder's reference steps (the elbow's does not: see how little it moves). At
1.5 s a push of 5 N·m for 50 ms hits the shoulder. With the defaults it moves no joint
further than 0.03 rad, and the arm is back within 2 mrad of where it was within 0.8 s.
The shoulder needs 9.8 N·m (and the elbow 2.9 N·m) just to hold the arm there against gravity.

What to try:
1. Raise Q_angle (or lower R_torque): the push moves the arm less and for a shorter time,
   and the motors answer it with more torque.
2. Raise Q_velocity: the elbow's reaction to the push and to the shoulder's step shrinks
   (more damping); the recovery is slower.
3. Fold the elbow (elbow q0 near 0 or 2.5 rad): M(q0) changes, so K does.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import mujoco
import numpy as np
import scipy.linalg
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.text import Annotation, Text
from numpy.typing import NDArray

from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.lesson import Challenge, Lesson, LessonRun, joint_step_keys
from lab.linearization import LinearModel
from lab.parameters import slider
from lab.plots.pole_map import rounded_view
from lab.plots.render import BlittedFigure, figure_state
from lab.plots.step_response import settled_note, settling_text, value_text
from lab.results import flattened
from lab.sim.reference import StepReference
from lab.sim.simulation import Simulation, SimulationConfig, SimulationResult
from lab.state_feedback_design import lqr
from lessons.lqr.shared import (
    ANGLE_COLORS,
    CURRENT_COLOR,
    LOST_CONTROL,
    MIN_ANGLE_SPAN_DEG,
    MODEL_FILE,
    STEP_TIME_S,
    TRADE_OFF_DECADES,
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
    integral,
    live_pushes,
    panel_title,
    show_poles,
    show_torque,
    step_title,
    time_view,
    toggle_reference,
)

#: The narrative of both LQR lessons (the arm lesson shows it too).
NARRATIVE = __doc__ or ""

# -- the single joint: step response and the trade-off curve --------------------------------------


@dataclass(frozen=True)
class Params:
    """The single-joint LQR lesson's parameters (the public headless interface)."""

    log10_q_angle: float = slider(
        2.0,
        low=-1.0,
        high=5.0,
        step=0.1,
        unit="log10(1/rad²)",
        label="log10 Q_angle",
        help="Price of angle error: Q_angle = 10^value per rad²; Bryson: 2 ↔ 0.1 rad acceptable",
        group="LQR weights",
    )
    log10_q_velocity: float = slider(
        0.0,
        low=-3.0,
        high=3.0,
        step=0.1,
        unit="log10(s²/rad²)",
        label="log10 Q_velocity",
        help="Price of speed: Q_velocity = 10^value s²/rad²; 0 ↔ 1 rad/s acceptable (damping)",
        group="LQR weights",
    )
    log10_r_torque: float = slider(
        0.0,
        low=-4.0,
        high=2.0,
        step=0.1,
        unit="log10(1/(N·m)²)",
        label="log10 R_torque",
        help="Price of torque: R_torque = 10^value per (N·m)²; Bryson: 0 ↔ 1 N·m acceptable",
        group="LQR weights",
    )
    q0_rad: float = slider(
        2.5,
        low=-3.1,
        high=3.1,
        step=0.05,
        unit="rad",
        label="operating angle q0",
        help="Where the joint is linearised and held (0 hangs down, ±π is upright)",
        group="Operating point",
    )
    step_rad: float = slider(
        0.2,
        low=-1.0,
        high=1.0,
        step=0.01,
        unit="rad",
        label="step",
        help=f"The reference steps from q0 to q0 + step at {STEP_TIME_S:g} s",
        group="Operating point",
    )
    torque_limit_nm: float = slider(
        10.0,
        low=0.5,
        high=50.0,
        step=0.5,
        unit="N·m",
        label="torque limit",
        help="Motor saturation (the LQR design does not know it)",
        group="Plant",
    )
    noise_std_rad: float = slider(
        0.0,
        low=0.0,
        high=0.01,
        step=0.0005,
        unit="rad",
        label="sensor noise σ",
        help="Standard deviation of the angle noise",
        group="Plant",
    )


@dataclass(frozen=True)
class Metrics:
    """The design and what the step did on the simulation (times from the step).

    Attributes:
        design: K (1 × 2 [N·m/rad, N·m·s/rad]), N̄ (1 × 1 [N·m/rad]) and the closed- and
            open-loop poles as [re, im] [rad/s] (in the JSON: its keys at the top level).
        step: The step (in the JSON: the step keys); its peak input is the largest |τ| from
            the step on [N·m], holding torque included.
        tracking_cost_rad2_s: ∫ e² dt from the step on, on the simulation [rad²·s].
        effort_nm2_s: ∫ (τ − τ∞)² dt from the step on, on the simulation [(N·m)²·s];
            τ∞ is the final torque (holding the new angle costs no effort here).
        linear_tracking_cost_rad2_s, linear_effort_nm2_s: The same on the linear closed loop.
    """

    design: DesignReport = field(metadata=flattened())
    step: StepMetrics = field(metadata=joint_step_keys())
    tracking_cost_rad2_s: float
    effort_nm2_s: float
    linear_tracking_cost_rad2_s: float
    linear_effort_nm2_s: float


def joint_design(model: mujoco.MjModel, params: Params) -> Design:
    """The LQR design the parameters describe, about q0."""
    return design_lqr(
        model, params.q0_rad, params.log10_q_angle, params.log10_q_velocity, params.log10_r_torque
    )


def _joint_targets(params: Params) -> tuple[FloatArray, FloatArray]:
    return np.array([params.q0_rad]), np.array([params.q0_rad + params.step_rad])


def config_of(params: Params) -> SimulationConfig:
    return SimulationConfig(
        torque_limit_nm=params.torque_limit_nm,
        noise_std_rad=params.noise_std_rad,
        limits=LOST_CONTROL,
    )


def build_simulation(model: mujoco.MjModel, params: Params) -> Simulation:
    """The joint at rest at q0, held by τ0; the reference steps to q0 + step at STEP_TIME_S."""
    config = config_of(params)
    controller = joint_design(model, params).controller(1.0 / config.control_rate_hz)
    base, stepped = _joint_targets(params)
    reference = StepReference(base, stepped, STEP_TIME_S)
    return Simulation(model, controller, reference, config, initial_q_rad=base)


def apply_params(simulation: Simulation, params: Params) -> None:
    """Change a live simulation in place: a new design (re-linearised at q0), torque limit and
    noise at once; pushes under way are kept; the reference moves to the new q0 or target."""
    config = dataclasses.replace(config_of(params), disturbances=live_pushes(simulation, None))
    design = joint_design(simulation.nominal_model, params)
    apply_design(simulation, design, config, _joint_targets(params)[1])


def toggle_step(simulation: Simulation, params: Params) -> None:
    """The "new step" button: step between q0 and q0 + step."""
    toggle_reference(simulation, *_joint_targets(params))


def step_costs(plant: LinearModel, K: FloatArray, step_rad: float) -> tuple[float, float]:
    """(∫ e² dt [rad²·s], ∫ (τ − τ∞)² dt [(N·m)²·s]) of a reference step on the linear loop.

    The step is the initial deviation z0 = [−s, 0] from the new equilibrium, ż = (A − B K) z,
    e = −C z and τ − τ∞ = −K z; each integral is z0ᵀ W z0 with W from a Lyapunov equation.
    """
    closed = plant.A - plant.B @ K
    z0 = np.zeros(plant.n_states)
    z0[0] = -step_rad
    tracking = scipy.linalg.solve_continuous_lyapunov(closed.T, -plant.C.T @ plant.C)
    effort = scipy.linalg.solve_continuous_lyapunov(closed.T, -K.T @ K)
    return float(z0 @ tracking @ z0), float(z0 @ effort @ z0)


class TradeOffCurve(NamedTuple):
    """Tracking error against effort on the linear closed loop, Q/R scaled by 10^k.

    Attributes:
        log10_scales: k, shape (N,); 0 is the current design.
        tracking_cost_rad2_s: ∫ e² dt per k, shape (N,) [rad²·s].
        effort_nm2_s: ∫ (τ − τ∞)² dt per k, shape (N,) [(N·m)²·s].
        closed_loop_poles: eig(A − B K) per k, shape (N, 2) [rad/s].
    """

    log10_scales: FloatArray
    tracking_cost_rad2_s: FloatArray
    effort_nm2_s: FloatArray
    closed_loop_poles: NDArray[np.complex128]


def trade_off_curve(params: Params, decades: Sequence[float] = TRADE_OFF_DECADES) -> TradeOffCurve:
    """The trade-off curve through the current design (linear, independent of the simulation).

    Cached on what it depends on: a slider that changes neither the design nor the step
    (torque limit, noise) keeps the curve.
    """
    return _trade_off_curve(
        params.q0_rad,
        params.log10_q_angle,
        params.log10_q_velocity,
        params.log10_r_torque,
        params.step_rad,
        tuple(decades),
    )


@functools.lru_cache(maxsize=8)
def _trade_off_curve(
    q0_rad: float,
    log10_q_angle: float,
    log10_q_velocity: float,
    log10_r_torque: float,
    step_rad: float,
    decades: tuple[float, ...],
) -> TradeOffCurve:
    params = Params(
        log10_q_angle=log10_q_angle,
        log10_q_velocity=log10_q_velocity,
        log10_r_torque=log10_r_torque,
        q0_rad=q0_rad,
        step_rad=step_rad,
    )
    design = joint_design(asset_model(MODEL_FILE), params)
    plant = design.plant
    tracking, effort, poles = [], [], []
    for k in decades:
        scaled = lqr(plant.A, plant.B, 10.0**k * design.Q, design.R)
        costs = step_costs(plant, scaled.K, params.step_rad)
        tracking.append(costs[0])
        effort.append(costs[1])
        poles.append(scaled.closed_loop_poles)
    curve = TradeOffCurve(np.array(decades), np.array(tracking), np.array(effort), np.array(poles))
    for values in curve:
        values.setflags(write=False)  # shared by every caller
    return curve


def measure(params: Params, result: SimulationResult) -> Metrics:
    """The design, the step metrics and both costs, on the simulation and the linear loop."""
    design = joint_design(asset_model(MODEL_FILE), params)
    linear = step_costs(design.plant, design.lqr.K, params.step_rad)
    trace = result.trace
    after = trace.t_s >= STEP_TIME_S
    step, simulated = StepMetrics.not_measured(), (math.nan, math.nan)
    if not result.diverged and np.count_nonzero(after) >= 10:
        t, q, tau = trace.t_s[after], trace.q[after, 0], trace.tau[after, 0]
        target = params.q0_rad + params.step_rad
        step = step_metrics(t, q, target, u=tau, step_time_s=STEP_TIME_S, y_initial=params.q0_rad)
        simulated = simulated_costs(t, q, tau, target)
    return Metrics(
        design_report(design),
        step,
        tracking_cost_rad2_s=simulated[0],
        effort_nm2_s=simulated[1],
        linear_tracking_cost_rad2_s=linear[0],
        linear_effort_nm2_s=linear[1],
    )


def simulated_costs(
    t_s: FloatArray, q_rad: FloatArray, tau_nm: FloatArray, target_rad: float
) -> tuple[float, float]:
    """(∫ e² dt, ∫ (τ − τ∞)² dt) over the samples; τ∞ is the mean over the last 5 %."""
    final = t_s >= t_s[-1] - 0.05 * (t_s[-1] - t_s[0])
    tau_final = float(np.mean(tau_nm[final]))
    return integral((target_rad - q_rad) ** 2, t_s), integral((tau_nm - tau_final) ** 2, t_s)


#: A step at least this big [rad] (both costs grow with its square: no easy way out).
CHALLENGE_STEP_RAD = 0.2
FAST_SETTLING_S = 0.45
OVERSHOOT_PCT = 5.0
LINEAR_SETTLING_S = 0.6
#: Largest relative difference between the simulated and the linear costs.
LINEAR_MATCH = 0.02
BIG_STEP_RAD = 0.6
BIG_STEP_ERROR_RAD = 0.003


def _fast_unsaturated(params: Params, metrics: Metrics) -> bool:
    step = metrics.step
    return (
        abs(params.step_rad) >= CHALLENGE_STEP_RAD
        and params.torque_limit_nm <= 10.0
        and step.peak_abs_input < params.torque_limit_nm - 1e-6
        and step.settling_time_s < FAST_SETTLING_S
        and step.overshoot_pct < OVERSHOOT_PCT
    )


def _linear_at_heart(params: Params, metrics: Metrics) -> bool:
    if abs(params.step_rad) < CHALLENGE_STEP_RAD:  # (no step, no costs to compare)
        return False
    tracking = metrics.tracking_cost_rad2_s / metrics.linear_tracking_cost_rad2_s
    effort = metrics.effort_nm2_s / metrics.linear_effort_nm2_s
    return (
        metrics.step.settling_time_s < LINEAR_SETTLING_S
        and abs(tracking - 1.0) < LINEAR_MATCH
        and abs(effort - 1.0) < LINEAR_MATCH
    )


def _big_step(params: Params, metrics: Metrics) -> bool:
    return (
        abs(params.step_rad) >= BIG_STEP_RAD
        and params.torque_limit_nm <= 20.0
        and abs(metrics.step.steady_state_error) < BIG_STEP_ERROR_RAD
        and metrics.step.overshoot_pct < OVERSHOOT_PCT
    )


CHALLENGES = (
    Challenge(
        "fast_unsaturated",
        "Fast without saturating",
        f"on a step of at least {CHALLENGE_STEP_RAD:g} rad with the torque limit ≤ 10 N·m: "
        f"2 % settling < {FAST_SETTLING_S:g} s, overshoot < {OVERSHOOT_PCT:g} % and the peak "
        "torque below the limit",
        _fast_unsaturated,
    ),
    Challenge(
        "linear_at_heart",
        "Where the linear model holds",
        f"on a step of at least {CHALLENGE_STEP_RAD:g} rad: 2 % settling < {LINEAR_SETTLING_S:g} s "
        f"and both measured costs within {LINEAR_MATCH * 100:g} % of the linear loop's (the ring)",
        _linear_at_heart,
    ),
    Challenge(
        "big_step",
        "A big step, no sag",
        f"on a step of at least {BIG_STEP_RAD:g} rad with the torque limit ≤ 20 N·m: "
        f"|steady-state error| < {BIG_STEP_ERROR_RAD:g} rad and overshoot < {OVERSHOOT_PCT:g} %",
        _big_step,
    ),
)


@dataclass
class _Report:
    """The persistent artists of one report figure (the shared panels and this lesson's)."""

    panels: ReportPanels
    reference: Line2D
    angle: Line2D
    angle_legend: Legend
    angle_title: Text
    curve: Line2D
    ring: Line2D
    star: Line2D
    decade_label: Annotation
    trade_legend: Legend
    blitted: BlittedFigure

    def changing(self) -> list[Artist]:
        return [
            self.reference,
            self.angle,
            self.angle_legend,
            self.angle_title,
            *self.panels.changing(),
            self.curve,
            self.ring,
            self.star,
            self.decade_label,
            self.trade_legend,
        ]


def _build_report(figure: Figure) -> _Report:
    panels = build_panels(figure, ("motor torque",), locus=True)
    angle_axes, trade_axes = panels.angle_axes, panels.other_axes
    reference = angle_axes.plot(
        [], [], color="0.45", linestyle="--", linewidth=1.2, label="reference"
    )[0]
    angle = angle_axes.plot([], [], color=ANGLE_COLORS[0], linewidth=1.6, label="joint angle")[0]
    angle_axes.set_ylabel("angle [deg]", fontsize=8)
    angle_legend = angle_axes.legend(loc="lower right", fontsize=7, frameon=False)
    angle_title = panel_title(angle_axes, "")
    curve = trade_axes.plot(
        [],
        [],
        marker="o",
        markersize=3,
        color="#1f77b4",
        linewidth=1.2,
        label="linear loop, Q/R × 10^k",
    )[0]
    ring = trade_axes.plot(
        [],
        [],
        marker="o",
        markersize=9,
        markerfacecolor="none",
        color="#1f77b4",
        linestyle="none",
    )[0]
    star = trade_axes.plot(
        [],
        [],
        marker="*",
        markersize=11,
        color=CURRENT_COLOR,
        linestyle="none",
        label="this run, simulated",
    )[0]
    decade_label = trade_axes.annotate(
        "", (0.0, 0.0), fontsize=7, color="0.35", xytext=(4, 2), textcoords="offset points"
    )
    trade_axes.set_xlabel("effort ∫(τ − τ∞)² dt [N²·m²·s]", fontsize=8)
    trade_axes.set_ylabel("∫e² dt [rad²·s]", fontsize=8)
    panel_title(trade_axes, "trade-off: tracking against effort")
    trade_legend = trade_axes.legend(loc="upper right", fontsize=7, frameon=False)
    report = _Report(
        panels,
        reference,
        angle,
        angle_legend,
        angle_title,
        curve,
        ring,
        star,
        decade_label,
        trade_legend,
        blitted(figure, []),
    )
    report.blitted.changing = report.changing()
    report.blitted.set_animated(True)
    return report


def _show_trade_off(report: _Report, curve: TradeOffCurve, metrics: Metrics) -> Hashable:
    """The linear curve, the current design on it (ring), this run on the simulation (star)."""
    effort, tracking = curve.effort_nm2_s, curve.tracking_cost_rad2_s
    report.curve.set_data(effort, tracking)
    here = int(np.argmin(np.abs(curve.log10_scales)))
    report.ring.set_data([effort[here]], [tracking[here]])
    report.star.set_data([metrics.effort_nm2_s], [metrics.tracking_cost_rad2_s])
    report.decade_label.set_text(f"× 10^{curve.log10_scales[0]:g}")
    report.decade_label.xy = (effort[0], tracking[0])
    x_view = rounded_view(np.append(effort, metrics.effort_nm2_s), pad_fraction=0.05)
    y_view = rounded_view(np.append(tracking, metrics.tracking_cost_rad2_s), pad_fraction=0.05)
    report.panels.other_axes.set_xlim(*x_view)
    report.panels.other_axes.set_ylim(*y_view)
    return x_view, y_view


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """Step response, torque, the pole map with the Q/R locus, and the trade-off curve.

    A figure drawn by this function before is updated in place (fast); any other is cleared.
    """
    params, metrics, trace = run.params, run.metrics, run.result.trace
    report = figure_state(figure).get("lqr_report")
    if report is None or not report.panels.is_on(figure):
        report = figure_state(figure)["lqr_report"] = _build_report(figure)
    panels = report.panels
    design = joint_design(asset_model(MODEL_FILE), params)
    curve = trade_off_curve(params)
    reference_deg, angle_deg = np.degrees(trace.q_ref[:, 0]), np.degrees(trace.q[:, 0])
    report.reference.set_data(trace.t_s, reference_deg)
    report.angle.set_data(trace.t_s, angle_deg)
    times = time_view(trace.t_s)
    panels.angle_axes.set_xlim(*times)
    angles = rounded_view(
        np.concatenate([reference_deg, angle_deg]), pad_fraction=0.05, min_span=MIN_ANGLE_SPAN_DEG
    )
    panels.angle_axes.set_ylim(*angles)
    step = (
        f"settling {settling_text(metrics.step, '.3f')}, overshoot "
        f"{value_text(metrics.step.overshoot_pct, '.1f', '%')}, error "
        f"{value_text(metrics.step.steady_state_error, '+.4f', 'rad')}"
        f"{settled_note(metrics.step)}"
    )
    torques = show_torque(panels, trace, params.torque_limit_nm)
    poles = show_poles(panels, design)
    # After the poles: the title may run on up to the pole map's tick labels, as they are now.
    report.angle_title.set_text(step_title(step, run, panels.step_fits()))
    locus = curve.closed_loop_poles.ravel()
    assert panels.locus is not None
    panels.locus.set_data(locus.real, locus.imag)
    trade_off = _show_trade_off(report, curve, metrics)
    panels.gain_title.set_text(gain_title(metrics.design.K, params, panels.title_lines))
    report.blitted.view = (times, angles, torques, poles, trade_off)


LESSON: Lesson[Params, Metrics] = Lesson(
    name="lqr",
    title="LQR and the Q/R trade-off",
    summary="Price angle error against torque: LQR's gain, its poles, and the trade-off curve.",
    narrative=NARRATIVE,
    params_type=Params,
    model_file=MODEL_FILE,
    duration_s=2.0,
    build_simulation=build_simulation,
    apply_params=apply_params,
    measure=measure,
    challenges=CHALLENGES,
    draw_report=draw_report,
    sweep_metrics=(
        ("settling_time_s", "settling time [s]"),
        ("peak_torque_nm", "peak torque [N·m]"),
        ("tracking_cost_rad2_s", "∫e² dt [rad²·s]"),
        ("effort_nm2_s", "∫(τ − τ∞)² dt [N²·m²·s]"),
    ),
    sweep_parameters=("log10_q_angle", "log10_q_velocity", "log10_r_torque", "step_rad"),
    new_step=toggle_step,
    camera_position=(0.55, -1.75, 1.2),
    camera_look_at=(0.0, 0.0, 0.75),
)
