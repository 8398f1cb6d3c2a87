"""What an MRAC run measured: the error, the gains against their matching values, V(t)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.controllers.mrac import GAIN_NAMES, lyapunov_matrix, matching_gains
from lab.lesson import joint_step_keys
from lab.sim.simulation import SimulationResult
from lab.sim.trace import Trace
from lessons.mrac.model import Params
from lessons.mrac.plant import STEP_SEQUENCE, lesson_joint


@dataclass(frozen=True)
class Estimate:
    """One adaptive gain at the end of the run against its matching value.

    Attributes:
        name: The gain (k_q [N·m/rad], k_qd [N·m·s/rad], k_r [N·m/rad], k_g [N·m]).
        estimate: k̂ at the end.
        true: k* of the true plant at the end (payload included if it was picked up).
        error_pct: 100 (k̂ − k*) / |k*|.
    """

    name: str
    estimate: float
    true: float
    error_pct: float


@dataclass(frozen=True)
class Metrics:
    """What the run did (e = q − q_m, the true angle against the model's).

    Attributes:
        step: The last step of the step sequence (not measured for the other references).
        rms_error_rad: RMS of e over the second half of the run [rad].
        max_error_rad: Largest |e| over the run [rad].
        estimates: Every adaptive gain against its matching value.
        gain_error_ratio: ‖k̂(end) − k*‖ / ‖k̂(0) − k*‖: below 1 the gains approached k*.
        gain_drift: ‖k̂(end) − k̂(half)‖ over the second half: how far the gains still wander.
        lyapunov_rise: The largest rise of V over any stretch of the run, as a fraction of
            V(0) (V jumps where a payload changes k*: measured only before that).
        discrete_margin: max over the run of ρ = h γ |φ|² ‖P B₀‖² / (J λ_min(Q)); the Euler
            step keeps V decreasing to first order while ρ < 1.
    """

    step: StepMetrics = field(metadata=joint_step_keys())
    rms_error_rad: float
    max_error_rad: float
    estimates: tuple[Estimate, ...]
    gain_error_ratio: float
    gain_drift: float
    lyapunov_rise: float
    discrete_margin: float


@dataclass(frozen=True)
class Adaptation:
    """A run's adaptation, sample by sample (computed from the trace and the true plant).

    Attributes:
        t_s: Time [s], shape (N,).
        error: e = [q − q_m, q̇ − q̇_m], shape (N, 2) [rad, rad/s].
        gains: k̂, shape (N, 4).
        matching: k* of the plant at each sample (it changes with the payload), shape (N, 4).
        lyapunov: V = eᵀ P e + (1/J) k̃ᵀ Γ⁻¹ k̃, shape (N,).
        q_model: q_m [rad], shape (N,).
    """

    t_s: np.ndarray
    error: np.ndarray
    gains: np.ndarray
    matching: np.ndarray
    lyapunov: np.ndarray
    q_model: np.ndarray


def adaptation(params: Params, trace: Trace) -> Adaptation:
    """The error, the gains, their matching values and V along the run."""
    model = params.reference_model
    before = lesson_joint()
    after = lesson_joint(params.payload_kg)
    loaded = (trace.t_s >= params.payload_at_s) & (params.payload_kg > 0)
    matching = np.where(
        loaded[:, None], matching_gains(after, model), matching_gains(before, model)
    )
    inertia = np.where(loaded, after.inertia_kg_m2, before.inertia_kg_m2)
    q_model, qd_model = trace.signals["q_model"][:, 0], trace.signals["qd_model"][:, 0]
    error = np.stack([trace.q[:, 0] - q_model, trace.qd[:, 0] - qd_model], axis=1)
    gains = trace.signals["gains"]
    P = lyapunov_matrix(model)
    mismatch = gains - matching
    lyapunov = np.einsum("ni,ij,nj->n", error, P, error) + np.sum(mismatch**2, axis=1) / (
        inertia * max(params.gamma, 1e-300)
    )
    return Adaptation(trace.t_s, error, gains, matching, lyapunov, q_model)


def lyapunov_rise(adapted: Adaptation, params: Params) -> float:
    """The largest rise of V above its running minimum, over V(0), before any payload."""
    unloaded = ~((adapted.t_s >= params.payload_at_s) & (params.payload_kg > 0))
    values = adapted.lyapunov[unloaded]
    if len(values) < 2 or not values[0] > 0:
        return math.nan
    return float(np.max(values - np.minimum.accumulate(values)) / values[0])


def discrete_margin(params: Params, trace: Trace) -> float:
    """max ρ = h γ |φ|² ‖P B₀‖² / (J λ_min(Q)) over the run (J the true inertia, Q = I)."""
    q, qd, r = trace.q_measured[:, 0], trace.qd[:, 0], trace.q_ref[:, 0]
    phi_squared = q**2 + qd**2 + r**2 + np.sin(q) ** 2
    P = lyapunov_matrix(params.reference_model)
    inertia = lesson_joint().inertia_kg_m2
    dt_s = float(trace.t_s[1] - trace.t_s[0]) if len(trace) > 1 else 0.001
    return float(dt_s * params.gamma * np.max(phi_squared) * (P[:, 1] @ P[:, 1]) / inertia)


def last_step(params: Params, trace: Trace) -> StepMetrics:
    """The step response of the step sequence's last step (others: not measured)."""
    if params.reference != "steps":
        return StepMetrics.not_measured()
    (previous_s, previous), (time_s, level) = STEP_SEQUENCE[-2], STEP_SEQUENCE[-1]
    after = trace.t_s >= time_s
    if np.count_nonzero(after) < 10 or previous_s >= time_s:
        return StepMetrics.not_measured()
    return step_metrics(
        trace.t_s[after], trace.q[after, 0], level, u=trace.tau[after, 0],
        step_time_s=time_s, y_initial=previous,
    )  # fmt: skip


def estimates_of(gains: np.ndarray, matching: np.ndarray) -> tuple[Estimate, ...]:
    """Each gain against its matching value (NaN gains give NaN estimates and errors)."""
    return tuple(
        Estimate(name, float(k), float(k_true), float(100.0 * (k - k_true) / abs(k_true)))
        for name, k, k_true in zip(GAIN_NAMES, gains, matching, strict=True)
    )


def _not_measured(params: Params, result: SimulationResult) -> Metrics:
    """A diverged or too short run: every metric NaN, the estimates' true values still given."""
    trace, nan = result.trace, math.nan
    ended_s = float(trace.t_s[-1]) if len(trace) else 0.0
    loaded = params.payload_kg > 0 and params.payload_at_s <= ended_s
    truth = lesson_joint(params.payload_kg if loaded else 0.0)
    matching = matching_gains(truth, params.reference_model)
    estimates = estimates_of(np.full(4, nan), matching)
    return Metrics(StepMetrics.not_measured(), nan, nan, estimates, nan, nan, nan, nan)


def measure(params: Params, result: SimulationResult) -> Metrics:
    trace = result.trace
    if result.diverged or len(trace) < 4:
        return _not_measured(params, result)
    adapted = adaptation(params, trace)
    half = len(trace) // 2
    e = adapted.error[:, 0]
    end, start = adapted.gains[-1], adapted.gains[0]
    truth = adapted.matching[-1]
    estimates = estimates_of(end, truth)
    initial_error = float(np.linalg.norm(start - truth))
    return Metrics(
        step=last_step(params, trace),
        rms_error_rad=float(np.sqrt(np.mean(e[half:] ** 2))),
        max_error_rad=float(np.max(np.abs(e))),
        estimates=estimates,
        gain_error_ratio=float(np.linalg.norm(end - truth) / initial_error)
        if initial_error > 0
        else math.nan,
        gain_drift=float(np.linalg.norm(end - adapted.gains[half])),
        lyapunov_rise=lyapunov_rise(adapted, params),
        discrete_margin=discrete_margin(params, trace),
    )
