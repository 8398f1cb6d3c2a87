"""The MPC lesson's challenges: numeric goals checked on the simulation."""

from __future__ import annotations

from lab.lesson import Challenge
from lessons.mpc.metrics import Metrics
from lessons.mpc.model import Params

#: The target must come at least this close to the limit for the limit challenges [rad].
NEAR_LIMIT_RAD = 0.1
#: "Kept the limit": past it by less than this [rad].
KEPT_LIMIT_RAD = 0.002
#: The step must settle (2 %) within this [s].
BRAKE_SETTLING_S = 0.6
#: The clipped LQR's challenge allows this long [s].
TAME_LQR_SETTLING_S = 0.35
#: A horizon this short or shorter for the short-horizon challenge [steps].
SHORT_HORIZON_STEPS = 8
#: Offset-free: |target − q| after the disturbance below this [rad], with a disturbance of at
#: least DISTURBANCE_NM.
OFFSET_FREE_RAD = 0.0005
DISTURBANCE_NM = 1.0
#: Real time: a horizon at least this long [steps].
REAL_TIME_HORIZON_STEPS = 50


def near_limit(params: Params) -> bool:
    return abs(params.target_rad) >= params.angle_max_rad - NEAR_LIMIT_RAD


def _brake_in_time(params: Params, metrics: Metrics) -> bool:
    return (
        params.controller == "mpc"
        and near_limit(params)
        and metrics.outcome.max_angle_violation_rad < KEPT_LIMIT_RAD
        and metrics.step.settling_time_s < BRAKE_SETTLING_S
    )


def _tame_lqr(params: Params, metrics: Metrics) -> bool:
    return (
        params.controller == "lqr_clipped"
        and near_limit(params)
        and metrics.outcome.max_angle_violation_rad < KEPT_LIMIT_RAD
        and metrics.step.settling_time_s < TAME_LQR_SETTLING_S
    )


def _short_horizon(params: Params, metrics: Metrics) -> bool:
    return (
        params.controller == "mpc"
        and near_limit(params)
        and params.horizon_steps <= SHORT_HORIZON_STEPS
        and metrics.outcome.max_angle_violation_rad < KEPT_LIMIT_RAD
    )


def _offset_free(params: Params, metrics: Metrics) -> bool:
    return (
        abs(params.disturbance_nm) >= DISTURBANCE_NM
        and metrics.outcome.final_error_rad < OFFSET_FREE_RAD
    )


def _real_time(params: Params, metrics: Metrics) -> bool:
    outcome = metrics.comparison["mpc"]
    return (
        params.controller == "mpc"
        and params.horizon_steps >= REAL_TIME_HORIZON_STEPS
        and outcome.fallbacks == 0
        and outcome.solve_time_p99_ms < metrics.control_period_ms
    )


CHALLENGES = (
    Challenge(
        "brake_in_time",
        "Brake in time",
        f"MPC, a target within {NEAR_LIMIT_RAD:g} rad of the limit: past the limit by less "
        f"than {KEPT_LIMIT_RAD * 1e3:g} mrad and settled within {BRAKE_SETTLING_S:g} s",
        _brake_in_time,
    ),
    Challenge(
        "tame_lqr",
        "Keep the limit without MPC",
        f"the clipped LQR, a target within {NEAR_LIMIT_RAD:g} rad of the limit: past it by less "
        f"than {KEPT_LIMIT_RAD * 1e3:g} mrad and settled within {TAME_LQR_SETTLING_S:g} s "
        "(only the weights may change)",
        _tame_lqr,
    ),
    Challenge(
        "short_horizon",
        "A short horizon that still keeps the limit",
        f"MPC with N ≤ {SHORT_HORIZON_STEPS}, a target within {NEAR_LIMIT_RAD:g} rad of the "
        f"limit: past it by less than {KEPT_LIMIT_RAD * 1e3:g} mrad",
        _short_horizon,
    ),
    Challenge(
        "offset_free",
        "No offset under a load",
        f"a disturbance of at least {DISTURBANCE_NM:g} N·m, and the angle ends within "
        f"{OFFSET_FREE_RAD * 1e3:g} mrad of the target",
        _offset_free,
    ),
    Challenge(
        "real_time",
        "A long horizon in real time",
        f"MPC with N ≥ {REAL_TIME_HORIZON_STEPS}: the 99th percentile of the solve time below "
        "the MPC period, no fallback",
        _real_time,
    ),
)
