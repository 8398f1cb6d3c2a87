"""Ziegler–Nichols: tuning a PID from one experiment on the loop.

## Learning goals
* Find the **ultimate gain** Ku and **period** Tu of a joint under P-only control — by hand,
  by a gain search, and by Åström–Hägglund's **relay** — and see that they agree with the
  phase crossover of the joint's linear model.
* Turn Ku, Tu (or an open-loop FOPDT fit K, L, T) into PID gains with the **tuning tables**, and
  compare what each rule does to a step: overshoot, settling, decay ratio, peak torque.
* See where the rules' assumptions hold (a joint held horizontal, nearly a double integrator)
  and where they do not (a joint that gravity makes stiff).

## The plant
The joint of `assets/joint.xml`, `I q̈ + b q̇ + m g l sin q = τ`, held about an operating angle
q0 (default 0.5 rad, where gravity loads it with g(q0) = m g l sin q0 = 2.35 N·m) with a
fixed feedforward τ0 = g(q0). The motor has an **actuator lag** T_a = 0.05 s and the angle is
measured θ = 0.03 s **late**: without them P control never oscillates (a pendulum's phase
never reaches −180°); with them Ku ≈ 1.3 N·m/rad at 0.5 rad, inside the Kp slider's range
(the tests check the lesson's crossover against python-control's ``margin`` on the Padé model). About q0, to first order,

    G(s) = e^{-sθ} / ((T_a s + 1)(I s² + b s + k)),   k = m g l cos q0,

and Ku = 1/|G(jω_pc)|, Tu = 2π/ω_pc at the phase crossover ∠G(jω_pc) = −180°. The lesson
solves that crossover (``ku_model``, ``tu_model``) and feeds it to the tables for the live arm.

## What to try
1. Rule "manual_p": raise Kp until the arm's small step rings without dying out or growing.
   That is Ku; the period of the ringing is Tu. Compare with ``ku_model`` in the report.
2. Run the **Ultimate gain search** (the same by-hand search, automated) and the **Relay test**
   (no instability needed: the relay drives the loop into a small limit cycle).
3. Run the **Open-loop step and FOPDT fit**: the open-loop joint rings, so an FOPDT model
   fits it poorly — Cohen–Coon's gains, built on that fit, are far above Ku at 0.5 rad and
   the loop rings up (watch it in the comparison).
4. Pick each rule and run **Compare the rules**. At 0.5 rad the gravity stiffness k = 4.3 N·m/rad
   is three times Ku: the rules' P term moves the arm only kp/(k + kp) of a step, and the
   integral creeps the rest. Set the operating angle to 1.57 rad (horizontal, k ≈ 0) with a
   step of 0.002–0.01 rad: now ZN PID gives its textbook decaying ring.
5. Switch **live relay** on: the live arm runs the relay test itself, u = τ0 ± d; watch the
   oscillation grow into a steady limit cycle of amplitude a and period Tu (ku = 4d/(πa)).
6. Headless, ``robot-lab run ziegler_nichols --json`` also runs the relay and the rule
   comparison on the sim (``measure_on_sim``, on by default there; off in the browser, where it
   would slow every slider change — the Experiments tab runs them on demand).

## The tables (Ku, Tu: closed loop; K, L, T: open-loop FOPDT)

| rule              | Kp                      | Ti                        | Td              |
|-------------------|-------------------------|---------------------------|-----------------|
| ZN P              | 0.5 Ku                  | –                         | –               |
| ZN PI             | 0.45 Ku                 | Tu / 1.2                  | –               |
| ZN PID            | 0.6 Ku                  | Tu / 2                    | Tu / 8          |
| Tyreus–Luyben PID | Ku / 3.2                | 2.2 Tu                    | Tu / 6.3        |
| Cohen–Coon PID    | (T/KL)(4/3 + r/4)       | L (32 + 6r)/(13 + 8r)     | 4L / (11 + 2r)  |

with r = L/T, Ki = Kp/Ti, Kd = Kp·Td. Ziegler and Nichols aimed at a **quarter decay**: each
overshoot a quarter of the one before.

## The relay
A relay ``u = τ0 ± d`` switched on the sign of the error drives the loop into a limit cycle of
amplitude a at about ω_pc. Its describing function N(a) = 4d/(πa) gives

    Ku ≈ 4d / (π a),   Tu ≈ the cycle's period.

N keeps only the first harmonic of the square wave, so the estimate is a few per cent off:
−1 % at 0.5 rad here, but −12 % held horizontal, where the phase creeps along −180°.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from matplotlib.figure import Figure
from scipy.optimize import brentq

from lab.analysis.step_metrics import step_metrics
from lab.controllers.base import Command, Observation
from lab.controllers.gravity import OperatingPointPid
from lab.controllers.pid import Pid, PidGains, PidOptions
from lab.lesson import (
    Challenge,
    Experiment,
    ExperimentResult,
    Lesson,
    LessonRun,
    step_metric_fields,
)
from lab.parameters import choice, slider, toggle
from lab.sim.reference import StepReference
from lab.sim.simulation import ProgressCallback, Simulation, SimulationResult
from lab.sim.trace import Trace
from lab.tuning import (
    FopdtFit,
    FopdtModel,
    JointPlant,
    Relay,
    cohen_coon,
    decay_ratio,
    fit_fopdt,
    growth_ratio,
    joint_parameters,
    relay_experiment,
    tyreus_luyben,
    ultimate_gain_search,
    ziegler_nichols,
)
from lab.tuning.joint_plant import LawController

#: Actuator time constant T_a [s] and measurement delay θ [s]: they give P control a finite Ku.
ACTUATOR_LAG_S = 0.05
MEASUREMENT_DELAY_S = 0.03
#: The reference steps at this time [s] of a live run.
STEP_TIME_S = 0.2
#: Open-loop torque step of the FOPDT experiment [N·m] and its length [s].
OPEN_LOOP_STEP_NM = 0.2
OPEN_LOOP_DURATION_S = 8.0
#: Length of one closed-loop comparison run after the step [s].
COMPARE_DURATION_S = 10.0
RULES = ("manual_p", "zn_p", "zn_pi", "zn_pid", "tyreus_luyben", "cohen_coon")
COMPARED = RULES[1:]


@dataclass(frozen=True)
class Params:
    """The Ziegler–Nichols lesson's parameters."""

    rule: str = choice(
        "zn_pid", RULES, label="rule", help="Which gains the live arm uses", group="Controller"
    )
    kp: float = slider(
        0.5,
        low=0.0,
        high=3.0,
        step=0.01,
        unit="N·m/rad",
        label="Kp (manual P)",
        help="P-only gain of the 'manual_p' rule: raise it until the ringing is sustained",
        group="Controller",
    )
    operating_angle_rad: float = slider(
        0.5,
        low=0.2,
        high=1.57,
        step=0.01,
        unit="rad",
        label="operating angle",
        help="Angle q0 the joint is held about (0 hangs down, 1.57 horizontal)",
        group="Plant",
    )
    step_rad: float = slider(
        0.02,
        low=0.001,
        high=0.1,
        step=0.001,
        unit="rad",
        label="step",
        help="Closed-loop step about q0 (keep it ≤ 0.01 rad held horizontal)",
        group="Plant",
    )
    torque_limit_nm: float = slider(
        20.0,
        low=1.0,
        high=50.0,
        step=0.5,
        unit="N·m",
        label="torque limit",
        help="Motor saturation",
        group="Plant",
    )
    relay_amplitude_nm: float = slider(
        0.05,
        low=0.01,
        high=0.5,
        step=0.01,
        unit="N·m",
        label="relay amplitude d",
        help="The relay switches the torque to τ0 ± d",
        group="Experiments",
    )
    relay_hysteresis_rad: float = slider(
        0.0,
        low=0.0,
        high=0.005,
        step=0.0001,
        unit="rad",
        label="relay hysteresis ε",
        help="Half-width of the relay's switching band (a noise band)",
        group="Experiments",
    )
    live_relay: bool = toggle(
        False,
        label="live relay",
        help="The live arm runs the relay test: watch the limit cycle grow and settle",
        group="Controller",
    )
    measure_on_sim: bool = toggle(
        False,
        label="measure on the sim (headless)",
        help="Headless runs also do the relay test and the rule comparison (slower)",
        group="Experiments",
    )


@dataclass(frozen=True)
class Metrics:
    """The live step's metrics, the model's Ku/Tu, every rule's gains (and, measured, the sim's)."""

    rise_time_s: float
    overshoot_pct: float
    settling_time_s: float
    steady_state_error_rad: float
    peak_torque_nm: float
    iae: float
    decay_ratio: float
    peak_ratio: float
    ku_model: float
    tu_model: float
    ku: float
    tu: float
    gains: dict[str, dict[str, float]] = field(default_factory=dict)
    rule_metrics: dict[str, dict[str, float | None]] = field(default_factory=dict)


# -- the plant and its model ---------------------------------------------------------------------


def plant_of(params: Params) -> JointPlant:
    return JointPlant(
        params.operating_angle_rad, ACTUATOR_LAG_S, MEASUREMENT_DELAY_S, params.torque_limit_nm
    )


@functools.cache
def ultimate_model(plant: JointPlant) -> tuple[float, float]:
    """Ku, Tu at the phase crossover of G(jω) = e^{-jωθ}/((T_a jω+1)(I(jω)² + b jω + k))."""
    p = joint_parameters(plant)
    inertia, b, k = p.inertia_kg_m2, p.damping_nms_rad, p.stiffness_nm_rad
    lag, delay = plant.actuator_lag_s, plant.measurement_delay_s

    def phase_past(omega: float) -> float:  # ∠G + π, continuous for ω > 0
        return (
            math.pi
            - omega * delay
            - math.atan(lag * omega)
            - math.atan2(b * omega, k - inertia * omega**2)
        )

    omegas = np.geomspace(1e-2, 1e3, 2000)
    signs = np.sign([phase_past(w) for w in omegas])
    i = int(np.flatnonzero(np.diff(signs) < 0)[0])
    omega = float(brentq(phase_past, omegas[i], omegas[i + 1], xtol=1e-12))
    magnitude = math.hypot(1.0, lag * omega) * abs(complex(k - inertia * omega**2, b * omega))
    return magnitude, 2 * math.pi / omega


@functools.cache
def fopdt_model(plant: JointPlant) -> FopdtFit:
    """The FOPDT fit of the linear model's open-loop torque step (exact ZOH; no simulation)."""
    from scipy.linalg import expm

    p = joint_parameters(plant)
    inertia, b, k, lag = (
        p.inertia_kg_m2,
        p.damping_nms_rad,
        p.stiffness_nm_rad,
        plant.actuator_lag_s,
    )
    # x = (q, q̇, τ):  I q̈ = τ − b q̇ − k q,  T_a τ̇ = u − τ
    A = np.array([[0, 1, 0], [-k / inertia, -b / inertia, 1 / inertia], [0, 0, -1 / lag]])
    B = np.array([0.0, 0.0, OPEN_LOOP_STEP_NM / lag])
    dt = 0.005
    t = np.arange(0.0, OPEN_LOOP_DURATION_S, dt)
    Phi = expm(np.block([[A, B[:, None]], [np.zeros((1, 4))]]) * dt)
    x, y = np.zeros(4), np.zeros(len(t))
    x[3] = 1.0
    for i in range(len(t)):
        y[i] = x[0]
        x = Phi @ x
    delayed = np.interp(t - plant.measurement_delay_s, t, y, left=0.0)
    return fit_fopdt(t, delayed, OPEN_LOOP_STEP_NM, step_time_s=0.0)


def rule_gains(ku: float, tu: float, fopdt: FopdtModel, manual_kp: float) -> dict[str, PidGains]:
    """Every rule's gains from Ku, Tu (closed-loop tables) and K, L, T (Cohen–Coon)."""
    return {
        "manual_p": PidGains(manual_kp),
        "zn_p": ziegler_nichols(ku, tu, "p").gains,
        "zn_pi": ziegler_nichols(ku, tu, "pi").gains,
        "zn_pid": ziegler_nichols(ku, tu, "pid").gains,
        "tyreus_luyben": tyreus_luyben(ku, tu, "pid").gains,
        "cohen_coon": cohen_coon(*fopdt, "pid").gains,
    }


def model_gains(params: Params) -> dict[str, PidGains]:
    plant = plant_of(params)
    ku, tu = ultimate_model(plant)
    return rule_gains(ku, tu, fopdt_model(plant).tangent, params.kp)


class OpenLoopStep:
    """No feedback: the torque τ0, stepped by OPEN_LOOP_STEP_NM at ``step_time_s``."""

    def __init__(self, tau0_nm: float, step_time_s: float) -> None:
        self.tau0_nm, self.step_time_s = tau0_nm, step_time_s
        self.dt_s = 0.001

    def reset(self) -> None:
        """No state."""

    def compute(self, observation: Observation) -> Command:
        step = OPEN_LOOP_STEP_NM if observation.t_s >= self.step_time_s else 0.0
        tau = np.array([self.tau0_nm + step])
        return Command(tau=tau, terms={"open_loop": tau})


# -- the live arm --------------------------------------------------------------------------------


def build_simulation(model: mujoco.MjModel, params: Params) -> Simulation:
    """The joint at rest at q0, the motor already carrying g(q0), a step at STEP_TIME_S."""
    plant = plant_of(params)
    q0 = params.operating_angle_rad
    tau0 = plant.gravity_torque_nm(model)
    controller = _live_controller(params, tau0)
    reference = StepReference(np.array([q0]), np.array([q0 + params.step_rad]), STEP_TIME_S)
    simulation = plant.simulation(controller, reference, model=model)
    # As after a brake release: the lagged motor already carries τ0 (else the arm drops first),
    # also after every reset.
    simulation.initial_tau_nm = np.array([tau0])
    simulation.reset()
    return simulation


def _operating_point_pid(gains: PidGains, tau0_nm: float, limit_nm: float) -> OperatingPointPid:
    """The rule's PID at 1 kHz about q0, saturated at the torque limit."""
    return OperatingPointPid(Pid(gains, 0.001, PidOptions(output_limit_nm=limit_nm)), tau0_nm)


def _live_controller(params: Params, tau0_nm: float) -> OperatingPointPid | LawController:
    """The chosen rule's PID, or (live relay on) the relay test itself."""
    if params.live_relay:
        relay = Relay(params.relay_amplitude_nm, params.relay_hysteresis_rad, bias=tau0_nm)
        return LawController(relay, 0.001)  # the same law relay_experiment uses
    gains = model_gains(params)[params.rule]
    return _operating_point_pid(gains, tau0_nm, params.torque_limit_nm)


def apply_params(simulation: Simulation, params: Params) -> None:
    """New gains, τ0 and torque limit at once (bumpless); a new q0 or step is a new step now;
    switching the live relay on or off swaps the controller."""
    controller = simulation.controller
    tau0 = plant_of(params).gravity_torque_nm(simulation.nominal_model)
    if isinstance(controller, OperatingPointPid) and not params.live_relay:
        controller.pid.gains = model_gains(params)[params.rule]
        controller.pid.options = PidOptions(output_limit_nm=params.torque_limit_nm)
        controller.feedforward = np.array([tau0])
    else:
        simulation.controller = _live_controller(params, tau0)
    simulation.config = dataclasses.replace(
        simulation.config, torque_limit_nm=params.torque_limit_nm
    )
    target = np.array([params.operating_angle_rad + params.step_rad])
    if not np.array_equal(simulation.reference.final_rad, target):
        now = simulation.time_s
        simulation.reference = StepReference(simulation.reference.position_rad(now), target, now)


def new_step(simulation: Simulation, params: Params) -> None:
    """The "new step" button: between q0 and q0 + step."""
    now = simulation.time_s
    current = simulation.reference.position_rad(now)
    q0 = np.array([params.operating_angle_rad])
    destination = q0 + params.step_rad if np.array_equal(current, q0) else q0
    simulation.reference = StepReference(current, destination, now)


def step_summary(trace: Trace, step_time_s: float, q0: float, target: float) -> dict[str, float]:
    """Step metrics, decay ratio and peak ratio of the joint's response from ``step_time_s``."""
    t, q, tau = trace.t_s, trace.q[:, 0], trace.tau[:, 0]
    step = step_metrics(t, q, target, u=tau, step_time_s=step_time_s, y_initial=q0)
    after = t >= step_time_s
    return {
        **step_metric_fields(step),
        "decay_ratio": decay_ratio(q[after], step.final_value, q0),
        "peak_ratio": growth_ratio(t[after], q[after]).ratio,
    }


def measure(
    params: Params, result: SimulationResult, progress: ProgressCallback | None = None
) -> Metrics:
    """The live step's metrics; with ``measure_on_sim`` also the relay's Ku, Tu and every rule
    (the relay is the first tenth of ``progress``, the rules the rest)."""
    plant = plant_of(params)
    ku_model, tu_model = ultimate_model(plant)
    gains = rule_gains(ku_model, tu_model, fopdt_model(plant).tangent, params.kp)
    q0 = params.operating_angle_rad
    trace = result.trace
    if result.diverged or np.count_nonzero(trace.t_s >= STEP_TIME_S) < 10:
        step = {**step_metric_fields(None), "decay_ratio": math.nan, "peak_ratio": math.nan}
    else:
        step = step_summary(trace, STEP_TIME_S, q0, q0 + params.step_rad)
    ku = tu = math.nan
    compared: dict[str, dict[str, float | None]] = {}
    if params.measure_on_sim:
        relay = run_relay(params)
        ku, tu = relay.ku, relay.tu
        rules_progress = None
        if progress is not None:
            report = progress
            report(0.1)
            rules_progress = lambda fraction: report(0.1 + 0.9 * fraction)  # noqa: E731
        compared = {
            rule: _json_ready(summary)
            for rule, (summary, _) in compare(params, rules_progress).items()
        }
    return Metrics(
        **step,
        ku_model=ku_model,
        tu_model=tu_model,
        ku=ku,
        tu=tu,
        gains={rule: dataclasses.asdict(g) for rule, g in gains.items()},
        rule_metrics=compared,
    )


def _json_ready(summary: dict[str, float]) -> dict[str, float | None]:
    return {key: value if math.isfinite(value) else None for key, value in summary.items()}


# -- challenges ----------------------------------------------------------------------------------


def _ku_by_hand(params: Params, metrics: Metrics) -> bool:
    return (
        params.rule == "manual_p"
        and abs(params.kp / metrics.ku_model - 1.0) <= 0.10
        and 0.98 <= metrics.peak_ratio <= 1.02
    )


def _quarter_decay(params: Params, metrics: Metrics) -> bool:
    reached = abs(metrics.steady_state_error_rad) < 0.15 * params.step_rad
    return params.rule != "manual_p" and reached and 0.15 <= metrics.decay_ratio <= 0.35


CHALLENGES = (
    Challenge(
        "ku_by_hand",
        "Find Ku by hand",
        "rule manual_p with Kp within 10 % of the model's Ku, and the ringing sustained: peak ratio 0.98–1.02 per cycle",
        _ku_by_hand,
    ),
    Challenge(
        "quarter_decay",
        "Quarter decay",
        "with one of the tuning rules, a decay ratio (second overshoot / first) of 0.15–0.35 and |steady-state error| < 15 % of the step",
        _quarter_decay,
    ),
)


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """The live step (angle and torque) and the rules' gains from the model's Ku, Tu."""
    p, m, trace = run.params, run.metrics, run.result.trace
    figure.clear()  # the server reuses one figure per lesson
    angle, torque = figure.subplots(2, 1, sharex=True)
    angle.plot(trace.t_s, trace.q_ref[:, 0], "k--", lw=1, label="reference")
    angle.plot(trace.t_s, trace.q[:, 0], label="q")
    angle.set_ylabel("angle [rad]")
    mode = f"relay ±{p.relay_amplitude_nm:g} N·m" if p.live_relay else p.rule
    angle.set_title(f"{mode}: Ku = {m.ku_model:.3g} N·m/rad, Tu = {m.tu_model:.3g} s (model)")
    angle.legend(loc="lower right", fontsize=8)
    torque.plot(trace.t_s, trace.tau[:, 0], color="tab:red")
    torque.set_ylabel("torque [N·m]")
    torque.set_xlabel("time [s]")
    lines = [
        f"{rule:14s} kp {g['kp']:.3g}  ki {g['ki']:.3g}  kd {g['kd']:.3g}"
        for rule, g in m.gains.items()
    ]
    passed = sum(c.passed for c in run.challenges)
    lines.append(f"decay ratio {m.decay_ratio:.2f}, peak ratio {m.peak_ratio:.2f}")
    lines.append(f"challenges {passed}/{len(run.challenges)} passed")
    angle.text(
        0.01,
        0.98,
        "\n".join(lines),
        transform=angle.transAxes,
        va="top",
        fontsize=7,
        family="monospace",
    )


# -- experiments ---------------------------------------------------------------------------------


def run_relay(params: Params) -> Any:
    return relay_experiment(
        plant_of(params), params.relay_amplitude_nm, params.relay_hysteresis_rad
    )


def _gain_search_run(params: Params, progress: ProgressCallback) -> ExperimentResult:
    progress(0.05)
    plant = plant_of(params)
    ku_model, tu_model = ultimate_model(plant)
    search = ultimate_gain_search(
        plant, 0.4 * ku_model, 3.0 * ku_model, step=params.step_rad, duration_s=10.0
    )
    progress(1.0)
    trials = [(t.kp, t.peak_ratio) for t in search.trials]
    summary = {
        "ku": search.ku,
        "tu": search.tu,
        "trials": len(trials),
        "ku_model": ku_model,
        "tu_model": tu_model,
    }
    markdown = (
        f"{len(trials)} P-only trials bracket Ku = **{search.ku:.3g} N·m/rad** (model {ku_model:.3g}), "
        f"Tu = **{search.tu:.3g} s** (model {tu_model:.3g}): below Ku the ringing decays, above it grows."
    )
    data = {
        "trials": trials,
        "ku": search.ku,
        "t": search.trace.t_s,
        "y": search.trace.y,
        "kp": search.trials[-1].kp,
    }
    return ExperimentResult(summary, markdown, data)


def _gain_search_draw(figure: Figure, result: ExperimentResult) -> None:
    data = result.data
    ratios, trace = figure.subplots(2, 1)
    kp, rho = zip(*data["trials"], strict=True)
    ratios.semilogy(kp, np.clip(rho, 1e-3, 1e3), "o")
    ratios.axhline(1.0, color="k", lw=0.8)
    ratios.axvline(data["ku"], color="tab:red", ls="--", label=f"Ku = {data['ku']:.3g}")
    ratios.set_xlabel("Kp [N·m/rad]")
    ratios.set_ylabel("peak ratio per cycle")
    ratios.legend(fontsize=8)
    trace.plot(data["t"], data["y"])
    trace.set_xlabel("time [s]")
    trace.set_ylabel("measured angle [rad]")
    trace.set_title("the trial closest to a sustained ringing")


def _relay_run(params: Params, progress: ProgressCallback) -> ExperimentResult:
    progress(0.05)
    relay = run_relay(params)
    ku_model, tu_model = ultimate_model(plant_of(params))
    progress(1.0)
    ku_off, tu_off = 100 * (relay.ku / ku_model - 1), 100 * (relay.tu / tu_model - 1)
    summary = {
        "ku": relay.ku,
        "tu": relay.tu,
        "amplitude_rad": relay.amplitude,
        "ku_model": ku_model,
        "tu_model": tu_model,
        "ku_error_pct": ku_off,
        "tu_error_pct": tu_off,
    }
    markdown = (
        f"Limit cycle of amplitude a = {relay.amplitude:.3g} rad for d = {relay.relay_amplitude:g} N·m: "
        f"Ku = 4d/(πa) = **{relay.ku:.3g} N·m/rad** ({ku_off:+.1f} % from the model), "
        f"Tu = **{relay.tu:.3g} s** ({tu_off:+.1f} %)."
    )
    trace = relay.trace
    data = {"t": trace.t_s, "u": trace.u, "y": trace.y, "q0": trace.operating_point, **summary}
    return ExperimentResult(summary, markdown, data)


def _relay_draw(figure: Figure, result: ExperimentResult) -> None:
    data = result.data
    angle, torque = figure.subplots(2, 1, sharex=True)
    angle.plot(data["t"], data["y"])
    angle.axhline(data["q0"], color="k", lw=0.8)
    angle.set_ylabel("measured angle [rad]")
    angle.set_title(
        f"a = {data['amplitude_rad']:.3g} rad, Tu = {data['tu']:.3g} s → Ku = {data['ku']:.3g} N·m/rad"
    )
    torque.plot(data["t"], data["u"], color="tab:red")
    torque.set_ylabel("relay torque [N·m]")
    torque.set_xlabel("time [s]")


def open_loop_step(params: Params) -> tuple[np.ndarray, np.ndarray, float]:
    """Time, measured angle and step time of a torque step τ0 → τ0 + OPEN_LOOP_STEP_NM on the sim."""
    plant = plant_of(params)
    controller = OpenLoopStep(plant.gravity_torque_nm(), plant.brake_time_s)
    trace = plant.run(
        plant.simulation(controller), plant.brake_time_s + OPEN_LOOP_DURATION_S, math.inf
    )
    return trace.t_s, trace.q_measured[:, 0], plant.brake_time_s


def _fopdt_run(params: Params, progress: ProgressCallback) -> ExperimentResult:
    progress(0.05)
    t, y, t0 = open_loop_step(params)
    progress(0.7)
    fit = fit_fopdt(t, y, OPEN_LOOP_STEP_NM, step_time_s=t0)
    progress(1.0)
    K, L, T = fit.tangent
    summary = {"K": K, "L": L, "T": T, "rms_error_rad": fit.rms_error_tangent}
    markdown = (
        f"Tangent fit: K = {K:.3g} rad/(N·m), L = {L:.3g} s, T = {T:.3g} s. The joint rings "
        "(a lightly damped pendulum), so a first-order model fits it poorly; Cohen–Coon's gains "
        "rest on this fit."
    )
    return ExperimentResult(summary, markdown, {"t": t, "y": y, "t0": t0, "fit": fit})


def _fopdt_draw(figure: Figure, result: ExperimentResult) -> None:
    data, fit = result.data, result.data["fit"]
    axes = figure.subplots()
    t, t0 = data["t"], data["t0"]
    axes.plot(t, data["y"], label="measured angle")
    axes.plot(
        t, fit.tangent.response(t, OPEN_LOOP_STEP_NM, t0, fit.y_initial), label="FOPDT (tangent)"
    )
    t_line = np.linspace(t0, fit.steepest_time_s + fit.tangent.T, 50)
    y_star = float(np.interp(fit.steepest_time_s, t, data["y"]))
    axes.plot(
        t_line,
        y_star + fit.steepest_slope * (t_line - fit.steepest_time_s),
        "k--",
        lw=0.8,
        label="tangent",
    )
    axes.set_ylim(np.min(data["y"]) - 0.01, np.max(data["y"]) + 0.01)
    axes.set_xlabel("time [s]")
    axes.set_ylabel("angle [rad]")
    axes.set_title(f"K = {fit.tangent.K:.3g}, L = {fit.tangent.L:.3g} s, T = {fit.tangent.T:.3g} s")
    axes.legend(fontsize=8)


def compare(
    params: Params, progress: ProgressCallback | None = None
) -> dict[str, tuple[dict[str, float], Trace]]:
    """Each rule's step on the sim (model Ku, Tu; Cohen–Coon from the model's FOPDT fit)."""
    plant = plant_of(params)
    q0, tau0 = params.operating_angle_rad, plant.gravity_torque_nm()
    gains = model_gains(params)
    step_time = plant.brake_time_s + STEP_TIME_S
    reference = StepReference(np.array([q0]), np.array([q0 + params.step_rad]), step_time)
    results = {}
    for k, rule in enumerate(COMPARED):
        controller = _operating_point_pid(gains[rule], tau0, params.torque_limit_nm)
        trace = plant.run(plant.simulation(controller, reference), step_time + COMPARE_DURATION_S)
        results[rule] = (step_summary(trace, step_time, q0, q0 + params.step_rad), trace)
        if progress is not None:
            progress((k + 1) / len(COMPARED))
    return results


def _compare_run(params: Params, progress: ProgressCallback) -> ExperimentResult:
    results = compare(params, progress)
    summary = {rule: _json_ready(metrics) for rule, (metrics, _) in results.items()}
    markdown = "| rule | overshoot [%] | settling [s] | decay ratio | peak torque [N·m] |\n|---|---|---|---|---|\n"
    markdown += "\n".join(
        f"| {rule} | {m['overshoot_pct']:.1f} | {m['settling_time_s']:.2f} | {m['decay_ratio']:.2f} | {m['peak_torque_nm']:.2f} |"
        for rule, (m, _) in results.items()
    )
    data = {rule: (trace.t_s, trace.q[:, 0], metrics) for rule, (metrics, trace) in results.items()}
    return ExperimentResult(
        summary, markdown, {"runs": data, "q0": params.operating_angle_rad, "step": params.step_rad}
    )


def _compare_draw(figure: Figure, result: ExperimentResult) -> None:
    axes = figure.subplots()
    q0, size = result.data["q0"], result.data["step"]
    for rule, (t, q, m) in result.data["runs"].items():
        label = f"{rule}: OS {m['overshoot_pct']:.0f} %, Ts {m['settling_time_s']:.1f} s, DR {m['decay_ratio']:.2f}"
        axes.plot(t, (q - q0) / size, label=label)
    axes.axhline(1.0, color="k", lw=0.8, ls="--")
    axes.set_ylim(-0.5, 2.5)
    axes.set_xlabel("time [s]")
    axes.set_ylabel("(q − q0) / step")
    axes.legend(fontsize=7)


EXPERIMENTS = (
    Experiment(
        "ultimate_gain_search",
        "Ultimate gain search",
        "P-only trials: raise Kp until the ringing is sustained, then bisect.",
        _gain_search_run,
        _gain_search_draw,
    ),
    Experiment(
        "relay_test",
        "Relay test",
        "A relay τ0 ± d drives a limit cycle: Ku = 4d/(πa), Tu its period.",
        _relay_run,
        _relay_draw,
    ),
    Experiment(
        "fopdt_fit",
        "Open-loop step and FOPDT fit",
        f"A {OPEN_LOOP_STEP_NM:g} N·m torque step without feedback, fitted with K e^(-Ls)/(Ts + 1).",
        _fopdt_run,
        _fopdt_draw,
    ),
    Experiment(
        "compare_rules",
        "Compare the rules",
        "The step with ZN P, PI, PID, Tyreus–Luyben and Cohen–Coon on the same axes.",
        _compare_run,
        _compare_draw,
    ),
)


LESSON: Lesson[Params, Metrics] = Lesson(
    name="ziegler_nichols",
    title="Ziegler–Nichols tuning",
    summary="Find Ku and Tu by hand, by a gain search and by a relay; tune with the ZN, TL and Cohen–Coon tables.",
    narrative=__doc__ or "",
    params_type=Params,
    model_file="joint.xml",
    duration_s=10.0,
    build_simulation=build_simulation,
    apply_params=apply_params,
    measure=measure,
    challenges=CHALLENGES,
    draw_report=draw_report,
    sweep_metrics=(
        ("overshoot_pct", "overshoot [%]"),
        ("settling_time_s", "settling time [s]"),
        ("decay_ratio", "decay ratio"),
        ("peak_ratio", "peak ratio per cycle"),
    ),
    sweep_parameters=("kp", "operating_angle_rad", "step_rad"),
    new_step=new_step,
    divergence_hint="Lower Kp below Ku (the report shows the model's Ku), or pick a tuning rule.",
    camera_position=(0.55, -1.75, 1.2),
    camera_look_at=(0.0, 0.0, 0.75),
    experiments=EXPERIMENTS,
    headless_defaults=(("measure_on_sim", True),),
)
