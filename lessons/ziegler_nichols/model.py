"""The Ziegler–Nichols lesson's parameters, metrics, the joint's model and the tuning rules' gains
(the narrative is in :mod:`lessons.ziegler_nichols`)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.controllers.base import Command, Observation
from lab.controllers.gravity import OperatingPointPid
from lab.controllers.pid import Pid, PidGains, PidOptions
from lab.lesson import joint_step_keys
from lab.parameters import choice, slider, toggle
from lab.results import flattened
from lab.sim.trace import Trace
from lab.tuning import (
    FopdtFit,
    FopdtModel,
    JointPlant,
    cohen_coon,
    decay_ratio,
    fit_fopdt,
    growth_ratio,
    joint_parameters,
    tyreus_luyben,
    ziegler_nichols,
)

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
class RingingStep:
    """A closed-loop step and how its ringing dies out (what the tuning rules aim at).

    Attributes:
        step: The joint's step metrics (in the JSON: the step keys).
        decay_ratio: Second overshoot over the first (a quarter is Ziegler and Nichols' aim).
        peak_ratio: Ratio of successive peaks per cycle (1: sustained, > 1: ringing up).
    """

    step: StepMetrics = field(metadata=joint_step_keys())
    decay_ratio: float
    peak_ratio: float

    @classmethod
    def not_measured(cls) -> RingingStep:
        """All NaN: the run diverged or never stepped."""
        return cls(StepMetrics.not_measured(), math.nan, math.nan)


@dataclass(frozen=True)
class Metrics:
    """The live step's metrics, the model's Ku/Tu, every rule's gains (and, measured, the sim's).

    Attributes:
        response: The live arm's step (in the JSON: its keys at the top level).
        ku_model, tu_model: Ku [N·m/rad] and Tu [s] at the linear model's phase crossover.
        ku, tu: The relay's, on the sim (NaN unless ``measure_on_sim``).
        gains: Every rule's PID gains from the model's Ku, Tu (and FOPDT fit).
        rule_metrics: Every compared rule's step on the sim (empty unless ``measure_on_sim``).
    """

    response: RingingStep = field(metadata=flattened())
    ku_model: float
    tu_model: float
    ku: float
    tu: float
    gains: dict[str, PidGains] = field(default_factory=dict)
    rule_metrics: dict[str, RingingStep] = field(default_factory=dict)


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


def operating_point_pid(gains: PidGains, tau0_nm: float, limit_nm: float) -> OperatingPointPid:
    """The rule's PID at 1 kHz about q0, saturated at the torque limit."""
    return OperatingPointPid(Pid(gains, 0.001, PidOptions(output_limit_nm=limit_nm)), tau0_nm)


def ringing_step(trace: Trace, step_time_s: float, q0: float, target: float) -> RingingStep:
    """Step metrics, decay ratio and peak ratio of the joint's response from ``step_time_s``."""
    t, q, tau = trace.t_s, trace.q[:, 0], trace.tau[:, 0]
    step = step_metrics(t, q, target, u=tau, step_time_s=step_time_s, y_initial=q0)
    after = t >= step_time_s
    return RingingStep(
        step,
        decay_ratio=decay_ratio(q[after], step.final_value, q0),
        peak_ratio=growth_ratio(t[after], q[after]).ratio,
    )
