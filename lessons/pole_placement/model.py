"""The pole-placement lesson's parameters, metrics, design (gains and observer) and the linear
prediction it is measured against (the narrative is in :mod:`lessons.pole_placement`)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import NDArray

from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.controllers.state_feedback import EstimateHistory, ObserverStateFeedback
from lab.lesson import joint_step_keys
from lab.linearization import LinearModel, linearize
from lab.parameters import slider, toggle
from lab.sim.assets import load_model
from lab.sim.simulation import SimulationConfig, SimulationResult
from lab.sim.trace import Trace
from lab.state_feedback_design import (
    DesignError,
    Domain,
    ackermann,
    discrete_poles,
    overshoot_from_zeta,
    place_poles,
    poles_from_wn_zeta,
    reference_gain,
    settling_time_estimate,
)

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

MODEL_FILE = "joint.xml"
#: The reference steps from q0 to q0 + step at this time [s] (the arm holds q0 before).
STEP_TIME_S = 0.2
#: The torque noise is measured over the last this long of a run [s] (the step has settled).
QUIET_WINDOW_S = 1.0
#: Estimates the live controller keeps (10 s at 1 kHz); a run's are recorded in its trace.
LIVE_HISTORY_LENGTH = 10_000


@dataclass(frozen=True)
class Params:
    """The pole-placement lesson's parameters (the public headless interface)."""

    wn_rad_s: float = slider(
        8.0,
        low=1.0,
        high=30.0,
        step=0.5,
        unit="rad/s",
        label="ωn",
        help="Natural frequency of the desired closed-loop poles (their distance from 0)",
        group="Controller poles",
    )
    zeta: float = slider(
        0.7,
        low=0.1,
        high=1.5,
        step=0.05,
        unit="-",
        label="ζ",
        help="Damping ratio of the desired poles (dimensionless; 1 = a double pole at −ωn)",
        group="Controller poles",
    )
    real_poles: bool = toggle(
        False,
        label="two real poles",
        help="Place two real poles at −ωn and −k·ωn instead (ζ is then not used)",
        group="Controller poles",
    )
    real_pole_ratio: float = slider(
        4.0,
        low=1.0,
        high=10.0,
        step=0.5,
        unit="× ωn",
        label="k",
        help="In the real-pole mode the second pole sits at −k·ωn (k = 1: a double pole)",
        group="Controller poles",
    )
    use_observer: bool = toggle(
        True,
        label="use observer",
        help="Feed back the observer's estimate; off = the measured state (noisy q, clean q̇)",
        group="Observer",
    )
    observer_speed: float = slider(
        3.0,
        low=2.0,
        high=5.0,
        step=0.25,
        unit="× poles",
        label="observer speed",
        help="The observer's poles are this multiple of the controller's poles",
        group="Observer",
    )
    start_offset_rad: float = slider(
        0.0,
        low=-0.2,
        high=0.2,
        step=0.01,
        unit="rad",
        label="start offset",
        help="The arm starts this far from q0, the estimate at q0 (applies at Reset)",
        group="Observer",
    )
    q0_rad: float = slider(
        1.0,
        low=0.0,
        high=2.8,
        step=0.05,
        unit="rad",
        label="operating angle q0",
        help="Where the joint is linearised and held (0 hangs down; > π/2 is above horizontal)",
        group="Task",
    )
    step_rad: float = slider(
        0.1,
        low=-1.0,
        high=1.0,
        step=0.01,
        unit="rad",
        label="step",
        help="The reference steps from q0 to q0 + step",
        group="Task",
    )
    noise_std_rad: float = slider(
        0.001,
        low=0.0,
        high=0.02,
        step=0.0005,
        unit="rad",
        label="sensor noise σ",
        help="Standard deviation of the position encoder's noise",
        group="Plant",
    )
    torque_limit_nm: float = slider(
        10.0,
        low=0.5,
        high=50.0,
        step=0.5,
        unit="N·m",
        label="torque limit",
        help="Motor saturation",
        group="Plant",
    )


@dataclass(frozen=True)
class Metrics:
    """The design (gains, poles, predictions) and what the simulation measured.

    Poles are [re, im] pairs [rad/s] in the s-plane, sorted by real then imaginary part. Step
    times are from the step at STEP_TIME_S.

    Attributes:
        K: State-feedback gain [N·m/rad, N·m·s/rad].
        L: Observer gain of the sampled observer, per control period [1, 1/s].
        reference_gain: N̄ [N·m/rad].
        holding_torque_nm: τ0, the torque that holds q0 still [N·m].
        open_loop_poles: eig(A).
        closed_loop_poles: eig(A − B K).
        observer_poles: ln(eig(Φ − L C))/h, the observer's poles as s-plane equivalents.
        predicted_settling_time_s: 4/σ of the slowest pole: 4/(ζ ωn) for ζ ≤ 1.
        predicted_overshoot_pct: 100·exp(−πζ/√(1 − ζ²)); 0 for real poles.
        predicted_peak_torque_nm: Largest |τ| of the linear prediction after the step.
        step: Measured on the simulated (true) angle (in the JSON: the step keys and
            ``final_angle_rad``).
        torque_noise_rms_nm: Standard deviation of the torque over the last QUIET_WINDOW_S.
        estimate_rms_error_rad: RMS of q̂ − q over the run.
        estimate_rms_error_rad_s: RMS of q̂̇ − q̇ over the run.
        prediction_rms_error_rad: RMS of q − q_linear over the run from the step on.
    """

    K: tuple[float, ...]
    L: tuple[float, ...]
    reference_gain: float
    holding_torque_nm: float
    open_loop_poles: tuple[tuple[float, float], ...]
    closed_loop_poles: tuple[tuple[float, float], ...]
    observer_poles: tuple[tuple[float, float], ...]
    predicted_settling_time_s: float
    predicted_overshoot_pct: float
    predicted_peak_torque_nm: float
    step: StepMetrics = field(metadata=joint_step_keys(final_angle_rad="final_value"))
    torque_noise_rms_nm: float
    estimate_rms_error_rad: float
    estimate_rms_error_rad_s: float
    prediction_rms_error_rad: float


# -- design ----------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)  # compared and hashed by identity: designs are cached
class Design:
    """The controller and observer the parameters ask for, on the joint linearised at q0.

    Attributes:
        plant: The linear model about (q0, τ0), measuring q only.
        poles: Requested controller poles [rad/s], shape (2,).
        K: Gain, shape (1, 2) [N·m/rad, N·m·s/rad]; ``eig(A − B K) = poles``.
        reference_gain: N̄, shape (1, 1) [N·m/rad].
        observer_poles: Requested observer poles [rad/s], shape (2,): speed × ``poles``.
        L: Sampled observer gain, shape (2, 1); ``eig(Φ − L C) = exp(observer_poles·h)``.
        dt_s: Control period h [s].
    """

    plant: LinearModel
    poles: ComplexArray
    K: FloatArray
    reference_gain: FloatArray
    observer_poles: ComplexArray
    L: FloatArray
    dt_s: float


def controller_poles(params: Params) -> ComplexArray:
    """The requested closed-loop poles [rad/s]: from ωn and ζ, or −ωn and −k·ωn."""
    wn = params.wn_rad_s
    if params.real_poles:
        return np.array([-params.real_pole_ratio * wn, -wn], dtype=complex)
    return poles_from_wn_zeta(wn, params.zeta)


def _place(A: FloatArray, B: FloatArray, poles: ComplexArray, domain: Domain) -> FloatArray:
    """K with eig(A − B K) = poles: Tits–Yang, or Ackermann for a repeated pole it refuses."""
    try:
        return place_poles(A, B, poles, domain=domain).K
    except DesignError:
        return ackermann(A, B, poles, domain=domain).K


def design(model: mujoco.MjModel, params: Params) -> Design:
    """Linearise at q0 and place the controller's and the observer's poles.

    Cached on the model and the parameters the design reads: a run builds its controller,
    measures and draws from one design, and a slider that moves no pole (noise, step, torque
    limit) keeps it. Its arrays are read only, since every caller shares them.
    """
    return _design(
        model,
        params.q0_rad,
        params.wn_rad_s,
        params.zeta,
        params.real_poles,
        params.real_pole_ratio,
        params.observer_speed,
    )


@functools.lru_cache(maxsize=16)
def _design(
    model: mujoco.MjModel,
    q0_rad: float,
    wn_rad_s: float,
    zeta: float,
    real_poles: bool,
    real_pole_ratio: float,
    observer_speed: float,
) -> Design:
    # Only the fields design reads: Params' other fields keep their defaults here.
    params = Params(
        wn_rad_s=wn_rad_s,
        zeta=zeta,
        real_poles=real_poles,
        real_pole_ratio=real_pole_ratio,
        observer_speed=observer_speed,
        q0_rad=q0_rad,
    )
    dt_s = 1.0 / SimulationConfig().control_rate_hz
    plant = _linearized(model, params.q0_rad)
    poles = controller_poles(params)
    K = _place(plant.A, plant.B, poles, "continuous")
    observer_poles = params.observer_speed * poles
    Phi, _ = plant.discrete_matrices(dt_s)
    z_poles = discrete_poles(observer_poles, dt_s)
    L = _place(Phi.T, plant.C.T, z_poles, "discrete").T  # observer_gain's dual, Ackermann-safe
    N = reference_gain(plant.A, plant.B, plant.C, K)
    for shared in (poles, K, N, observer_poles, L):
        shared.setflags(write=False)
    return Design(plant, poles, K, N, observer_poles, L, dt_s)


@functools.lru_cache(maxsize=16)
def _linearized(model: mujoco.MjModel, q0_rad: float) -> LinearModel:
    """The joint linearised at q0: what a pole or observer slider leaves alone (~1-2 ms of
    finite differences saved on each of their changes). Shared by the designs: read only."""
    plant = linearize(model, q0_rad)
    for shared in (plant.A, plant.B, plant.C, plant.D, plant.A_discrete, plant.B_discrete,
                   plant.q0, plant.tau0):  # fmt: skip
        shared.setflags(write=False)
    return plant


@functools.cache
def asset_model() -> mujoco.MjModel:
    """assets/joint.xml, compiled once per process (read only: designs and runs copy it)."""
    return load_model(MODEL_FILE)


def controller_of(
    plan: Design, params: Params, history_length: int = LIVE_HISTORY_LENGTH
) -> ObserverStateFeedback:
    """The observer-based controller; with the observer off it feeds the measured state."""
    return ObserverStateFeedback(
        plan.plant,
        plan.K,
        plan.L,
        plan.reference_gain,
        plan.dt_s,
        use_true_state=not params.use_observer,
        history_length=max(1, history_length),
    )


# -- prediction and measurement --------------------------------------------------------------------


class Prediction(NamedTuple):
    """The linear loop's response at the trace's samples (noise-free, unsaturated).

    Attributes:
        t_s: Times [s], shape (N,).
        q, qd: Angle [rad] and velocity [rad/s], shape (N,).
        q_hat, qd_hat: The observer's estimates [rad, rad/s], shape (N,).
        tau: Torque τ0 + u [N·m], shape (N,).
    """

    t_s: FloatArray
    q: FloatArray
    qd: FloatArray
    q_hat: FloatArray
    qd_hat: FloatArray
    tau: FloatArray


def linear_prediction(plan: Design, params: Params, t_s: FloatArray) -> Prediction:
    """Simulate the sampled linear loop in z = (x, x̂): z⁺ = M z + G r, u = F z + N̄ r.

    Exactly the controller's law on MuJoCo's own sampled model Φ, Γ, so for a small step the
    only differences from the sim are noise, saturation and sin q.
    """
    return _linear_prediction(plan, params, _Samples(t_s))


class _Samples:
    """Sample times as a cache key (hashed by value)."""

    def __init__(self, t_s: FloatArray) -> None:
        self.t_s = t_s
        self._hash = hash((t_s.shape, t_s.tobytes()))

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Samples) and np.array_equal(self.t_s, other.t_s)


@functools.lru_cache(maxsize=4)
def _linear_prediction(plan: Design, params: Params, samples: _Samples) -> Prediction:
    """The run's measurement and its report ask for the same prediction: computed once.

    (``plan`` is one of :func:`design`'s cached designs, hashed by identity.)
    """
    t_s = samples.t_s
    Phi, Gamma = plan.plant.discrete_matrices(plan.dt_s)
    K, L, C, N = plan.K, plan.L, plan.plant.C, plan.reference_gain
    zero = np.zeros_like(K)
    F = np.hstack([zero, -K]) if params.use_observer else np.hstack([-K, zero])
    M = np.vstack([np.hstack([Phi, np.zeros_like(Phi)]), np.hstack([L @ C, Phi - L @ C])])
    M += np.vstack([Gamma, Gamma]) @ F
    G = np.vstack([Gamma, Gamma]) @ N
    r = np.where(t_s >= STEP_TIME_S, params.step_rad, 0.0)
    inputs = G[:, 0] * r[:, np.newaxis]  # row k: G r_k
    states = np.array(_iterated(M, (params.start_offset_rad, 0.0, 0.0, 0.0), inputs.tolist()))
    states = states.reshape(len(t_s), 4)
    u = states @ F[0] + N[0, 0] * r
    q0, tau0 = params.q0_rad, float(plan.plant.tau0[0])
    prediction = Prediction(
        t_s, q0 + states[:, 0], states[:, 1], q0 + states[:, 2], states[:, 3], tau0 + u
    )
    for values in prediction[1:]:
        values.setflags(write=False)  # shared by every caller
    return prediction


def _iterated(
    M: FloatArray, z0: tuple[float, float, float, float], inputs: list[list[float]]
) -> list[tuple[float, float, float, float]]:
    """z_0, z_1, … with z_{k+1} = M z_k + inputs[k], in plain floats: a numpy product per
    sample cost ~2 µs (~6 ms a 3 s run), these ~1 µs. Within 1e-12 of numpy's (OpenBLAS's
    gemv fuses multiply-adds; the loop is stable, so the last bits do not grow): tested in
    tests/test_pole_placement.py."""
    (m11, m12, m13, m14), (m21, m22, m23, m24), (m31, m32, m33, m34), (m41, m42, m43, m44) = (
        M.tolist()
    )
    z1, z2, z3, z4 = z0
    states = []
    for g1, g2, g3, g4 in inputs:
        states.append((z1, z2, z3, z4))
        z1, z2, z3, z4 = (
            m11 * z1 + m12 * z2 + m13 * z3 + m14 * z4 + g1,
            m21 * z1 + m22 * z2 + m23 * z3 + m24 * z4 + g2,
            m31 * z1 + m32 * z2 + m33 * z3 + m34 * z4 + g3,
            m41 * z1 + m42 * z2 + m43 * z3 + m44 * z4 + g4,
        )
    return states


def recorded_estimate(trace: Trace) -> EstimateHistory:
    """The observer's estimates during a run, as the simulation recorded them: the controller's
    signals ``q_hat`` and ``qd_hat``, one row per control period."""
    x_hat = np.hstack([trace.signals["q_hat"], trace.signals["qd_hat"]])
    return EstimateHistory(trace.t_s, x_hat)


def predicted_settling_time_s(params: Params, poles: ComplexArray) -> float:
    """4/(ζ ωn) for a complex or double pair; else 4/σ of the slowest (dominant) pole."""
    if not params.real_poles and params.zeta <= 1.0:
        return settling_time_estimate(params.wn_rad_s, params.zeta)
    return 4.0 / float(np.min(-poles.real))


def _pairs(poles: np.ndarray) -> tuple[tuple[float, float], ...]:
    ordered = np.asarray(poles, dtype=complex)
    ordered = ordered[np.lexsort((ordered.imag, ordered.real))]
    return tuple((float(p.real), float(p.imag)) for p in ordered)


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def measure(params: Params, result: SimulationResult) -> Metrics:
    """The design, the linear prediction and the step as simulated (the design is re-derived
    from assets/joint.xml, exactly as the run built it)."""
    plan = design(asset_model(), params)
    trace = result.trace
    prediction = linear_prediction(plan, params, trace.t_s)
    history = recorded_estimate(trace)
    Phi, _ = plan.plant.discrete_matrices(plan.dt_s)
    observer_z = np.linalg.eigvals(Phi - plan.L @ plan.plant.C).astype(complex)
    after = trace.t_s >= STEP_TIME_S
    zeta = 1.0 if params.real_poles else params.zeta
    return Metrics(
        K=tuple(float(k) for k in plan.K[0]),
        L=tuple(float(value) for value in plan.L[:, 0]),
        reference_gain=float(plan.reference_gain[0, 0]),
        holding_torque_nm=float(plan.plant.tau0[0]),
        open_loop_poles=_pairs(np.linalg.eigvals(plan.plant.A)),
        closed_loop_poles=_pairs(np.linalg.eigvals(plan.plant.A - plan.plant.B @ plan.K)),
        observer_poles=_pairs(np.log(observer_z) / plan.dt_s),
        predicted_settling_time_s=predicted_settling_time_s(params, plan.poles),
        predicted_overshoot_pct=overshoot_from_zeta(zeta),
        predicted_peak_torque_nm=float(np.max(np.abs(prediction.tau[after]), initial=0.0)),
        step=_step(params, result),
        torque_noise_rms_nm=_torque_noise(trace),
        estimate_rms_error_rad=_rms(history.x_hat[:, 0] - trace.q[:, 0]),
        estimate_rms_error_rad_s=_rms(history.x_hat[:, 1] - trace.qd[:, 0]),
        prediction_rms_error_rad=_rms(trace.q[after, 0] - prediction.q[after]),
    )


def _step(params: Params, result: SimulationResult) -> StepMetrics:
    """The measured step (NaN if the run diverged or never stepped)."""
    trace = result.trace
    if result.diverged or np.count_nonzero(trace.t_s >= STEP_TIME_S) < 10:
        return StepMetrics.not_measured()
    return step_metrics(
        trace.t_s,
        trace.q[:, 0],
        params.q0_rad + params.step_rad,
        u=trace.tau[:, 0],
        step_time_s=STEP_TIME_S,
        y_initial=params.q0_rad,
    )


def _torque_noise(trace: Trace) -> float:
    if not len(trace):
        return math.nan
    quiet = trace.t_s >= trace.t_s[-1] - QUIET_WINDOW_S
    return float(np.std(trace.tau[quiet, 0]))
