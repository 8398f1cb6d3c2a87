"""What a run measured: the tracking error (and the other controller's on the same run), every
estimate against MuJoCo's truth, the sliding variable, and the initial error dying out."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.lesson import joint_step_keys
from lab.regressor import PARAMETER_NAMES
from lab.results import flattened, omitted
from lab.sim.simulation import SimulationResult
from lessons.adaptive_arm.model import CONTROLLERS, Params, arm_model, geometry, true_theta
from lessons.adaptive_arm.plant import build_simulation

#: The initial error's die-out is read as a step with this settling band (a fraction of e0):
#: the adaptive loop's error rides at a few tenths of a mrad on the moving trajectory.
SETTLING_BAND = 0.1


@dataclass(frozen=True)
class Tracking:
    """How one run tracked, over its second half.

    Attributes:
        rms_error_rad: The largest per-joint RMS of the error [rad].
        max_error_rad: The largest |e| of any joint [rad].
        rms_error_per_joint_rad: Each joint's RMS error [rad].
    """

    rms_error_rad: float
    max_error_rad: float
    rms_error_per_joint_rad: tuple[float, ...]

    @classmethod
    def not_measured(cls) -> Tracking:
        return cls(math.nan, math.nan, (math.nan, math.nan))


@dataclass(frozen=True)
class Estimate:
    """One parameter's estimate at the end of the run against the plant's true value then.

    Attributes:
        name: The parameter (see lab.regressor.PARAMETER_NAMES).
        estimate: θ̂_i (SI).
        true: θ_i from MuJoCo's model of the plant (SI).
        error_pct: 100 (θ̂_i − θ_i) / θ_i [%].
    """

    name: str
    estimate: float
    true: float
    error_pct: float


@dataclass(frozen=True)
class Metrics:
    """One run's metrics.

    Attributes:
        step: Joint 1's initial error dying out, read as a step y = e0 − e(t) with a 10 % band.
        tracking: This run's tracking (JSON: its keys at the top level).
        rms_s_rad_s: RMS of ‖s‖ over the second half [rad/s] (NaN for computed torque).
        estimates: Each θ̂_i at the end against θ_i (empty for computed torque).
        payload_estimate_kg: (θ̂3 − θ3 of the empty arm) / l2: the payload the estimate of link
            2's first moment implies [kg] (NaN for computed torque).
        payload_true_kg: What the plant carries at the end [kg].
        comparison: Controller → its tracking on the same trajectory, plant and pick-up: this
            run's own, and with ``compare_on_sim`` the other controller's.
        theta_true_history: θ of the plant at every sample, shape (N, 6) (for the report).
    """

    step: StepMetrics = field(metadata=joint_step_keys())
    tracking: Tracking = field(metadata=flattened())
    rms_s_rad_s: float
    estimates: tuple[Estimate, ...]
    payload_estimate_kg: float
    payload_true_kg: float
    comparison: Mapping[str, Tracking]
    theta_true_history: np.ndarray = field(metadata=omitted(), repr=False)


def second_half(result: SimulationResult) -> np.ndarray:
    t = result.trace.t_s
    return np.asarray(t >= 0.5 * (t[-1] + t[1] - t[0])) if len(t) else np.zeros(0, bool)


def tracking(result: SimulationResult) -> Tracking:
    trace = result.trace
    window = second_half(result)
    if result.diverged or np.count_nonzero(window) < 10:
        return Tracking.not_measured()
    error = (trace.q - trace.q_ref)[window]
    rms = np.sqrt(np.mean(error**2, axis=0))
    return Tracking(float(rms.max()), float(np.abs(error).max()), tuple(rms.tolist()))


def carried_kg(params: Params, t_s: np.ndarray) -> np.ndarray:
    """The payload the plant carries at each time [kg] (the headless schedule)."""
    held = params.payload_held and params.payload_kg > 0
    return np.where(held & (t_s >= params.pick_up_at_s - 1e-9), params.payload_kg, 0.0)


def initial_error_step(params: Params, result: SimulationResult) -> StepMetrics:
    trace = result.trace
    if result.diverged or len(trace) < 10 or params.initial_error_rad == 0:
        return StepMetrics.not_measured()
    e0 = params.initial_error_rad
    error = trace.q_ref[:, 0] - trace.q[:, 0]
    return step_metrics(
        trace.t_s,
        e0 - error,
        e0,
        u=trace.tau,
        step_time_s=0.0,
        y_initial=0.0,
        settling_band=SETTLING_BAND,
    )


def compare(params: Params, result: SimulationResult) -> dict[str, Tracking]:
    """This run's tracking; with ``compare_on_sim`` also the other controller's on the same
    trajectory and plant (it runs as long as this one did)."""
    compared: dict[str, Tracking] = {}
    ran_s = float(result.trace.t_s[-1]) + 0.001 if len(result.trace) else 0.0
    for law in CONTROLLERS:
        if law == params.controller:
            compared[law] = tracking(result)
        elif not params.compare_on_sim:
            continue
        elif ran_s > 0:
            varied = dataclasses.replace(params, controller=law, compare_on_sim=False)
            compared[law] = tracking(build_simulation(arm_model(), varied).run(ran_s))
        else:
            compared[law] = Tracking.not_measured()
    return compared


def measure(params: Params, result: SimulationResult) -> Metrics:
    trace = result.trace
    payload = carried_kg(params, trace.t_s)
    history = np.array([true_theta(mass) for mass in payload]) if len(trace) else np.zeros((0, 6))
    estimates: tuple[Estimate, ...] = ()
    rms_s = payload_estimate = math.nan
    theta_hat = trace.signals.get("theta_hat")
    if theta_hat is not None and len(trace) and not result.diverged:
        final, truth = theta_hat[-1], history[-1]
        estimates = tuple(
            Estimate(name, float(final[i]), float(truth[i]), float(100 * (final[i] / truth[i] - 1)))
            for i, name in enumerate(PARAMETER_NAMES)
        )
        s = trace.signals["s"][second_half(result)]
        rms_s = float(np.sqrt(np.mean(np.sum(s**2, axis=1))))
        payload_estimate = float((final[2] - true_theta(0.0)[2]) / geometry().l2_m)
    return Metrics(
        step=initial_error_step(params, result),
        tracking=tracking(result),
        rms_s_rad_s=rms_s,
        estimates=estimates,
        payload_estimate_kg=payload_estimate,
        payload_true_kg=float(payload[-1]) if len(payload) else math.nan,
        comparison=compare(params, result),
        theta_true_history=history,
    )
