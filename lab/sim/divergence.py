"""Detecting a simulation that has blown up (unstable gains are a lesson, not a crash)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

#: MuJoCo warnings that mean the state is no longer trustworthy.
_FATAL_WARNINGS = {
    mujoco.mjtWarning.mjWARN_BADQPOS: "MuJoCo found NaN/inf or a huge value in the joint angles",
    mujoco.mjtWarning.mjWARN_BADQVEL: "MuJoCo found NaN/inf or a huge value in the velocities",
    mujoco.mjtWarning.mjWARN_BADQACC: "MuJoCo found NaN/inf or a huge value in the accelerations",
    mujoco.mjtWarning.mjWARN_BADCTRL: "the controller commanded a NaN or infinite torque",
}


_INFINITY = math.inf


@dataclass(frozen=True)
class Divergence:
    """Why and when a simulation was stopped.

    Attributes:
        time_s: Simulation time at detection [s].
        reason: A sentence for the student.
    """

    time_s: float
    reason: str


@dataclass(frozen=True)
class DivergenceLimits:
    """Bounds beyond which the closed loop is declared unstable.

    Attributes:
        max_abs_q_rad: Joint angle bound [rad] (100 turns).
        max_abs_qd_rad_s: Joint speed bound [rad/s].
        max_abs_error_rad: Bound on |q − q_ref| [rad]. A torque-limited arm never blows up
            numerically: with unstable gains it swings over the top and spins. A lesson sets
            this (e.g. to one full turn) to call that what it is, an unstable loop.
    """

    max_abs_q_rad: float = 200.0 * np.pi
    max_abs_qd_rad_s: float = 1000.0
    max_abs_error_rad: float = math.inf


def check_tracking_error(
    q_rad: Sequence[float], q_ref_rad: Sequence[float], t_s: float, limits: DivergenceLimits
) -> Divergence | None:
    """A Divergence if any joint is further than ``limits.max_abs_error_rad`` from its reference."""
    bound = limits.max_abs_error_rad
    for q, q_ref in zip(q_rad, q_ref_rad, strict=True):
        if abs(q - q_ref) > bound:
            turns = bound / (2 * math.pi)
            return Divergence(
                t_s,
                f"the joint swung {abs(q - q_ref):.1f} rad ({turns:g} turn"
                f"{'s' if turns != 1 else ''} or more) away from its reference: the loop is unstable",
            )
    return None


def check_state(
    expected_time_s: float,
    time_s: float,
    qpos: Sequence[float],
    qvel: Sequence[float],
    limits: DivergenceLimits,
    q_rad: Sequence[float] = (),
    q_ref_rad: Sequence[float] = (),
    warning_counts: Sequence[int] | None = None,
) -> Divergence | None:
    """Return a :class:`Divergence` if the state just stepped to is lost, out of bounds,
    non-finite, or was reset by MuJoCo; None if it is fine.

    Plain floats in, checked in that order: the tracking error of the actuated joints ``q_rad``
    against ``q_ref_rad`` (only if ``limits.max_abs_error_rad`` is finite), MuJoCo's fatal
    warnings (if ``warning_counts``, ``data.warning.number``, is given), time, velocities, angles.
    This runs every control period, so a fine state costs a few comparisons.

    Args:
        expected_time_s: The time the step should have reached [s]. MuJoCo's automatic reset on
            a bad state sends ``time_s`` backwards, which is how that reset is seen even when
            its warning counter was cleared.
        time_s: ``data.time`` after the step [s].
        qpos: All of ``data.qpos``. qvel: All of ``data.qvel``.
        limits: The bounds; they catch a blow-up long before MuJoCo's own 1e10 threshold.
        q_rad: The actuated joints' angles [rad]. q_ref_rad: Their references [rad].
        warning_counts: MuJoCo's warning counters; None skips them (reading costs ~0.5 µs, so
            the simulation reads them only every few control periods).
    """
    bound = limits.max_abs_error_rad
    if bound < _INFINITY:
        for q, q_ref in zip(q_rad, q_ref_rad, strict=True):
            if abs(q - q_ref) > bound:
                return check_tracking_error(q_rad, q_ref_rad, expected_time_s, limits)
    if warning_counts is not None:
        for warning, reason in _FATAL_WARNINGS.items():
            if warning_counts[warning] > 0:
                return Divergence(expected_time_s, reason)
    if time_s < expected_time_s - 1e-9:
        return Divergence(expected_time_s, "MuJoCo reset the unstable simulation")
    max_qd = limits.max_abs_qd_rad_s
    for value in qvel:
        if not -max_qd <= value <= max_qd:  # also true for NaN
            return Divergence(
                expected_time_s,
                f"a joint spun faster than {max_qd:.0f} rad/s (or became NaN): the loop is unstable",
            )
    max_q = limits.max_abs_q_rad
    for value in qpos:
        if not -max_q <= value <= max_q:
            return Divergence(
                expected_time_s, "a joint wound up more than 100 turns (or became NaN)"
            )
    return None
