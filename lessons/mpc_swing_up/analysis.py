"""What a swing-up run did: when it reached upright, how many swings it took, how long the
solves took against their period, and how high a constant torque alone would lift the link."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Upright means within this angle of ±π (mod 2π) [rad] (about 6°).
UPRIGHT_TOLERANCE_RAD = 0.1
#: A run reached upright if it stayed there at least this long, to the end of the run [s].
UPRIGHT_HOLD_S = 0.5
#: The angular velocity must pass this far beyond zero for a reversal to count [rad/s]
#: (hysteresis: the stillness on arrival upright is not a swing).
SWING_DEAD_BAND_RAD_S = 0.05


def distance_from_upright_rad(q_rad: FloatArray) -> FloatArray:
    """|q − (nearest odd multiple of π)| [rad], elementwise."""
    return np.abs(np.abs(np.remainder(np.asarray(q_rad, dtype=float), 2 * np.pi) - np.pi))


@dataclass(frozen=True)
class Arrival:
    """When the link reached upright for good.

    Attributes:
        reached: It stayed within :data:`UPRIGHT_TOLERANCE_RAD` of upright from ``time_s`` to the
            end of the run, at least :data:`UPRIGHT_HOLD_S`.
        time_s: The first instant of that final stay [s]; NaN if not reached.
        index: Its sample index (the trace's length if not reached).
    """

    reached: bool
    time_s: float
    index: int


def arrival(t_s: FloatArray, q_rad: FloatArray) -> Arrival:
    """The final stay upright of a trace (see :class:`Arrival`)."""
    near = distance_from_upright_rad(q_rad) < UPRIGHT_TOLERANCE_RAD
    outside = np.flatnonzero(~near)
    start = 0 if outside.size == 0 else int(outside[-1]) + 1
    if start >= len(t_s) or t_s[-1] - t_s[start] < UPRIGHT_HOLD_S:
        return Arrival(False, math.nan, len(t_s))
    return Arrival(True, float(t_s[start]), start)


def swing_count(qd_rad_s: FloatArray, dead_band_rad_s: float = SWING_DEAD_BAND_RAD_S) -> int:
    """Reversals of the angular velocity: sign changes of q̇, each counted once q̇ has passed
    ``dead_band_rad_s`` beyond zero the other way (so a slow creep at rest counts none)."""
    count, sign = 0, 0
    for value in np.asarray(qd_rad_s, dtype=float):
        now = 1 if value > dead_band_rad_s else (-1 if value < -dead_band_rad_s else 0)
        if now and sign and now != sign:
            count += 1
        sign = now or sign
    return count


@dataclass(frozen=True)
class SolveTimes:
    """The solves' wall times against the MPC period.

    Attributes:
        solves: Number of solves. median_ms, p99_ms, max_ms: Their wall times [ms] (NaN if
        none). period_ms: The MPC period [ms]. overruns: Solves longer than the period (the
        simulation waited for each). fallbacks: Solves that failed and fell back.
    """

    solves: int
    median_ms: float
    p99_ms: float
    max_ms: float
    period_ms: float
    overruns: int
    fallbacks: int


def solve_times(times_s: FloatArray, period_s: float, fallbacks: int) -> SolveTimes:
    """Median, p99 and max of the solves' wall times ``times_s`` [s] and the overruns."""
    times_ms = np.asarray(times_s, dtype=float) * 1000.0
    if times_ms.size == 0:
        return SolveTimes(0, math.nan, math.nan, math.nan, period_s * 1000.0, 0, fallbacks)
    return SolveTimes(
        solves=int(times_ms.size),
        median_ms=float(np.median(times_ms)),
        p99_ms=float(np.percentile(times_ms, 99)),
        max_ms=float(np.max(times_ms)),
        period_ms=period_s * 1000.0,
        overruns=int(np.count_nonzero(times_ms > period_s * 1000.0)),
        fallbacks=fallbacks,
    )


def direct_lift_angle_rad(torque_nm: float, gravity_torque_nm: float) -> float:
    """How far a constant torque τ lifts the undamped link from hanging at rest [rad].

    Energy: the torque's work τ q equals the gain in potential energy m g l (1 − cos q) at the
    turning point, the first root q > 0 of ``τ q = m g l (1 − cos q)``. If τ ≥ m g l·0.7246 (the
    root vanishes) the link goes over the top and the answer is inf.
    """
    ratio = torque_nm / gravity_torque_nm
    if ratio <= 0:
        return 0.0

    def excess(q: float) -> float:
        return ratio * q - (1.0 - math.cos(q))

    grid = np.linspace(1e-3, 2 * math.pi, 2000)
    values = np.array([excess(q) for q in grid])
    crossing = np.flatnonzero(values < 0)
    if crossing.size == 0:
        return math.inf
    k = int(crossing[0])
    return float(scipy.optimize.brentq(excess, grid[k - 1], grid[k]))
