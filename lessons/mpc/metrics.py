"""What a run of the MPC lesson measured: the limits kept or not, the solve times against the
period, the offset-free hold, the predictions against what happened, and the horizon sweep."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.lesson import joint_step_keys
from lab.results import flattened, omitted
from lab.sim.simulation import SimulationResult
from lab.sim.trace import Trace
from lessons.mpc.model import (
    CONTROLLERS,
    DISTURBANCE_TIME_S,
    STEP_TIME_S,
    Params,
    asset_model,
    build_simulation,
    design_of,
    period_of,
    plant_of,
    targets,
)

#: The steady-state error after the disturbance is averaged over the run's last this long [s].
FINAL_WINDOW_S = 0.2
#: The predictions the report draws and the metrics check were made this long after the step [s].
PREDICTION_DELAYS_S = (0.05, 0.15, 0.4)
#: The horizons of the sweep.
SWEEP_HORIZONS = (2, 5, 10, 20, 40)


class Outcome(NamedTuple):
    """How one controller did on the scenario.

    Attributes:
        max_angle_violation_rad: How far the stepping joint went past ±angle_max_rad (0 if never).
        max_abs_torque_nm: The largest |τ| any motor applied [N·m].
        solve_time_median_ms, solve_time_p99_ms, solve_time_max_ms: Time to compute the input
            at each MPC instant [ms] (update and solve of the QP; the clipped LQR's product).
        fallbacks: MPC instants whose solve failed, where the clipped LQR input was applied.
        closed_loop_cost: ``Σ δxᵀ Q δx + δuᵀ R δu`` over the MPC instants from the step to the
            disturbance, δ from the target and the torque holding it (the cost MPC minimises).
        step_overshoot_pct: Of the step (up to the disturbance).
        final_error_rad: |target − q| of the stepping joint, averaged over the run's last 0.2 s
            (after the disturbance: zero if offset-free).
    """

    max_angle_violation_rad: float
    max_abs_torque_nm: float
    solve_time_median_ms: float
    solve_time_p99_ms: float
    solve_time_max_ms: float
    fallbacks: int
    closed_loop_cost: float
    step_overshoot_pct: float
    final_error_rad: float

    @classmethod
    def not_measured(cls) -> Outcome:
        return cls(
            math.nan, math.nan, math.nan, math.nan, math.nan, 0, math.nan, math.nan, math.nan
        )


class Prediction(NamedTuple):
    """One solve's predicted angles of the stepping joint against what then happened.

    Attributes:
        time_s: When the QP was solved [s].
        t_s: The predicted instants, shape (N + 1,) [s].
        predicted_rad: The predicted angles, shape (N + 1,).
        actual_rad: The simulated angles at those instants (NaN past the run's end).
        max_error_rad: The largest |predicted − actual| over the horizon.
    """

    time_s: float
    t_s: tuple[float, ...]
    predicted_rad: tuple[float, ...]
    actual_rad: tuple[float, ...]
    max_error_rad: float


class SweepPoint(NamedTuple):
    """MPC with one horizon on the same scenario."""

    horizon_steps: int
    closed_loop_cost: float
    max_angle_violation_rad: float
    solve_time_median_ms: float


@dataclass(frozen=True)
class Metrics:
    """One run's metrics.

    Attributes:
        step: The stepping joint's step, up to the disturbance (in the JSON: the step keys).
        outcome: This run's controller (in the JSON: its keys at the top level).
        control_period_ms: The MPC (and clipped LQR) period [ms].
        comparison: ``lqr_clipped`` and ``mpc`` on the same scenario, each an Outcome.
        prediction_errors_rad: Each drawn MPC prediction's largest error over its horizon
            [rad] (from the MPC run, whichever controller this run is).
        horizon_sweep: With ``horizon_sweep``, MPC for each of SWEEP_HORIZONS; else empty.
        predictions: The predictions themselves (for the report; not in the JSON).
        comparison_traces: Each controller's trace (for the report; not in the JSON).
    """

    step: StepMetrics = field(metadata=joint_step_keys())
    outcome: Outcome = field(metadata=flattened())
    control_period_ms: float
    comparison: Mapping[str, Outcome]
    prediction_errors_rad: tuple[float, ...]
    horizon_sweep: tuple[SweepPoint, ...]
    predictions: tuple[Prediction, ...] = field(default=(), metadata=omitted())
    comparison_traces: Mapping[str, Trace] = field(default_factory=dict, metadata=omitted())


def max_angle_violation(params: Params, trace: Trace) -> float:
    """How far |q| of the stepping joint went past angle_max_rad [rad] (0 if never)."""
    if len(trace) == 0:
        return math.nan
    return max(0.0, float(np.max(np.abs(trace.q[:, 0]))) - params.angle_max_rad)


def solve_times_s(trace: Trace) -> np.ndarray:
    """The solve time at each MPC instant [s] (the signal is NaN in between)."""
    times = trace.signals.get("solve_time")
    if times is None:
        return np.zeros(0)
    values = times[:, 0]
    return values[np.isfinite(values)]


def fallbacks(trace: Trace) -> int:
    """MPC instants whose solve failed (counted where a solve happened)."""
    flags = trace.signals.get("fallback")
    if flags is None:
        return 0
    solved = np.isfinite(trace.signals["solve_time"][:, 0])
    return int(np.count_nonzero(flags[solved, 0] > 0.5))


def instants(params: Params, trace: Trace) -> np.ndarray:
    """The indices of the samples at the MPC instants."""
    steps = int(round(period_of(params) * 1000.0))
    return np.arange(0, len(trace), steps)


def closed_loop_cost(params: Params, trace: Trace) -> float:
    """``Σ δxᵀ Q δx + δuᵀ R δu`` at the MPC instants in [STEP_TIME_S, DISTURBANCE_TIME_S)."""
    design = design_of(params)
    _, stepped = targets(params)
    index = instants(params, trace)
    t = trace.t_s[index]
    window = index[(t >= STEP_TIME_S) & (t < DISTURBANCE_TIME_S)]
    if window.size == 0:
        return math.nan
    dx = np.hstack([trace.q[window] - stepped, trace.qd[window]])
    du = trace.tau[window] - design.plant.tau0
    stage = np.einsum("ki,ij,kj->k", dx, design.Q, dx) + np.einsum("ki,ij,kj->k", du, design.R, du)
    return float(np.sum(stage))


def step_of(params: Params, result: SimulationResult) -> StepMetrics:
    """The stepping joint's step from STEP_TIME_S to the disturbance."""
    trace = result.trace
    window = (trace.t_s >= STEP_TIME_S) & (trace.t_s < DISTURBANCE_TIME_S)
    start, stepped = targets(params)
    if result.diverged or np.count_nonzero(window) < 10 or stepped[0] == start[0]:
        return StepMetrics.not_measured()
    return step_metrics(
        trace.t_s[window],
        trace.q[window, 0],
        float(stepped[0]),
        u=trace.tau[window],
        step_time_s=STEP_TIME_S,
        y_initial=float(start[0]),
    )


def outcome_of(params: Params, result: SimulationResult) -> Outcome:
    """How this run did (NaN where it diverged)."""
    trace = result.trace
    if result.diverged or len(trace) < 10:
        return Outcome.not_measured()
    times_ms = 1e3 * solve_times_s(trace)
    _, stepped = targets(params)
    final = trace.t_s >= trace.t_s[-1] - FINAL_WINDOW_S
    step = step_of(params, result)

    def stat(values: np.ndarray, percentile: float) -> float:
        return float(np.percentile(values, percentile)) if values.size else math.nan

    return Outcome(
        max_angle_violation_rad=max_angle_violation(params, trace),
        max_abs_torque_nm=float(np.max(np.abs(trace.tau))),
        solve_time_median_ms=stat(times_ms, 50),
        solve_time_p99_ms=stat(times_ms, 99),
        solve_time_max_ms=stat(times_ms, 100),
        fallbacks=fallbacks(trace),
        closed_loop_cost=closed_loop_cost(params, trace),
        step_overshoot_pct=step.overshoot_pct,
        final_error_rad=float(abs(stepped[0] - np.mean(trace.q[final, 0]))),
    )


def predictions(params: Params, trace: Trace) -> tuple[Prediction, ...]:
    """The solves PREDICTION_DELAYS_S after the step, against the simulated angles."""
    signal = trace.signals.get("predicted_q")
    if signal is None or len(trace) == 0:
        return ()
    n = trace.q.shape[1]
    steps = int(round(period_of(params) * 1000.0))
    found = []
    for delay in PREDICTION_DELAYS_S:
        k = int(round((STEP_TIME_S + delay) * 1000.0 / steps)) * steps
        if k >= len(trace) or not math.isfinite(trace.signals["solve_time"][k, 0]):
            continue
        predicted = signal[k].reshape(-1, n)[:, 0]
        indices = k + steps * np.arange(predicted.size)
        inside = indices < len(trace)
        actual = np.full(predicted.size, math.nan)
        actual[inside] = trace.q[indices[inside], 0]
        t_s = trace.t_s[k] + period_of(params) * np.arange(predicted.size)
        error = np.abs(predicted - actual)[inside]
        found.append(
            Prediction(
                float(trace.t_s[k]),
                tuple(t_s.tolist()),
                tuple(predicted.tolist()),
                tuple(actual.tolist()),
                float(error.max()) if error.size else math.nan,
            )
        )
    return tuple(found)


def run_scenario(params: Params, duration_s: float) -> SimulationResult:
    """The lesson's scenario run headless with ``params`` (on its own plant's model)."""
    model = asset_model(plant_of(params).model_file)
    return build_simulation(model, params).run(duration_s)


def horizon_sweep(params: Params, duration_s: float) -> tuple[SweepPoint, ...]:
    """MPC for each of SWEEP_HORIZONS on the same scenario (cached: see :func:`_horizon_free`)."""
    return _horizon_sweep(_horizon_free(params), duration_s)


@functools.lru_cache(maxsize=8)
def _horizon_sweep(params: Params, duration_s: float) -> tuple[SweepPoint, ...]:
    points = []
    for horizon in SWEEP_HORIZONS:
        varied = dataclasses.replace(params, controller="mpc", horizon_steps=float(horizon))
        result = run_scenario(varied, duration_s)
        outcome = outcome_of(varied, result)
        points.append(
            SweepPoint(
                horizon,
                outcome.closed_loop_cost,
                outcome.max_angle_violation_rad,
                outcome.solve_time_median_ms,
            )
        )
    return tuple(points)


def _horizon_free(params: Params) -> Params:
    """``params`` with the horizon and the report's sweep toggle set to fixed values: the key of
    the runs that do not depend on them (the clipped LQR's, the sweep's), so that moving the
    horizon slider reruns MPC only (the clipped LQR's run was ~20 % of a run of the lesson).
    Every other parameter is in the key, so changing any of them runs them again."""
    return dataclasses.replace(params, horizon_steps=1.0, horizon_sweep=False)


def comparison_run(params: Params, duration_s: float) -> SimulationResult:
    """The run of ``params.controller`` that the comparison sets beside this one: MPC's run
    afresh, the clipped LQR's cached on the parameters other than the horizon (it has none;
    its recorded solve times are then those of its first run)."""
    if params.controller == "lqr_clipped":
        return _clipped_lqr_run(_horizon_free(params), duration_s)
    return run_scenario(params, duration_s)


@functools.lru_cache(maxsize=8)
def _clipped_lqr_run(params: Params, duration_s: float) -> SimulationResult:
    return run_scenario(params, duration_s)


def measure(params: Params, result: SimulationResult) -> Metrics:
    """This run, the other controller on the same scenario, and (if asked) the sweep."""
    trace = result.trace
    duration = float(trace.t_s[-1]) + 1e-3 if len(trace) else 0.0
    outcomes, traces = {params.controller: outcome_of(params, result)}, {params.controller: trace}
    for name in CONTROLLERS:
        if name != params.controller and duration > 0:
            other = dataclasses.replace(params, controller=name)
            other_result = comparison_run(other, duration)
            outcomes[name], traces[name] = outcome_of(other, other_result), other_result.trace
    mpc_trace = traces.get("mpc")
    drawn = predictions(params, mpc_trace) if mpc_trace is not None else ()
    sweep = horizon_sweep(params, duration) if params.horizon_sweep and duration > 0 else ()
    return Metrics(
        step=step_of(params, result),
        outcome=outcomes[params.controller],
        control_period_ms=1e3 * period_of(params),
        comparison={name: outcomes.get(name, Outcome.not_measured()) for name in CONTROLLERS},
        prediction_errors_rad=tuple(p.max_error_rad for p in drawn),
        horizon_sweep=sweep,
        predictions=drawn,
        comparison_traces=traces,
    )
