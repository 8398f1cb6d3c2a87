"""Discrete PID with each textbook refinement switchable.

The control law, evaluated once per control period h = ``dt_s`` (backward differences)::

    e_k   = r_k − y_k
    P_k   = Kp · e_k
    I_k   = I_{k−1} + Ki · h · e_k                        (+ anti-windup, below)
    x_k   = e_k   (derivative on error)   or   −y_k  (derivative on measurement)
    D_k   = Kd · d_k,  d_k = d_{k−1} + α · ((x_k − x_{k−1})/h − d_{k−1}),  α = h / (h + 1/(2π f_c))
    u_k   = sat(P_k + I_k + D_k + u_ff)

With no cutoff (``derivative_cutoff_hz=None``) α = 1: the raw backward difference. The integral
state holds Ki·∫e, so changing Ki live does not bump the output.

Anti-windup:
    * ``"clamping"`` (conditional integration): the integrator is frozen while the output is
      saturated and the error would drive it further into saturation.
    * ``"back_calculation"``: I_k += h/T_t · (sat(u_k) − u_k), pulling the integrator back by the
      amount of saturation, with tracking time T_t (default √(Ti·Td), or Ti when Td = 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from lab.controllers.base import Command, Observation, Terms
from lab.errors import LabError

AntiWindup = Literal["none", "clamping", "back_calculation"]


_NO_SIGNALS: dict[str, float] = {}
#: Builds a Command without NamedTuple's Python-level ``__new__`` (one is built 1000×/s).
_new_command = tuple.__new__
#: The names of the PID's terms, without and with a feedforward.
_PID_TERMS = ("p", "i", "d")
_PID_GRAVITY_TERMS = ("p", "i", "d", "gravity")


@dataclass(frozen=True)
class PidGains:
    """Parallel-form PID gains.

    Attributes:
        kp: Proportional gain [N·m/rad].
        ki: Integral gain [N·m/(rad·s)]; ki = kp / Ti.
        kd: Derivative gain [N·m·s/rad]; kd = kp · Td.
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0


@dataclass(frozen=True)
class PidOptions:
    """The switchable refinements of the PID law.

    Attributes:
        derivative_on_measurement: Differentiate −y instead of e (no derivative kick at a step).
        derivative_cutoff_hz: Cutoff of the first-order derivative filter [Hz]; None = no filter.
        anti_windup: ``"none"``, ``"clamping"`` or ``"back_calculation"``.
        output_limit_nm: Symmetric output saturation [N·m]; None = unlimited.
        tracking_time_s: Back-calculation tracking time T_t [s]; None = √(Ti·Td) (Ti if Td = 0).
    """

    derivative_on_measurement: bool = False
    derivative_cutoff_hz: float | None = None
    anti_windup: AntiWindup = "none"
    output_limit_nm: float | None = None
    tracking_time_s: float | None = None

    def __post_init__(self) -> None:
        if self.derivative_cutoff_hz is not None and not self.derivative_cutoff_hz > 0:
            raise LabError(
                f"derivative_cutoff_hz must be > 0 Hz or None, got {self.derivative_cutoff_hz}"
            )
        if self.output_limit_nm is not None and not self.output_limit_nm > 0:
            raise LabError(f"output_limit_nm must be > 0 N·m or None, got {self.output_limit_nm}")
        if self.tracking_time_s is not None and not self.tracking_time_s > 0:
            raise LabError(f"tracking_time_s must be > 0 s or None, got {self.tracking_time_s}")
        if self.anti_windup not in ("none", "clamping", "back_calculation"):
            raise LabError(
                f"anti_windup must be 'none', 'clamping' or 'back_calculation', "
                f"got {self.anti_windup!r}"
            )


def derivative_filter_alpha(dt_s: float, cutoff_hz: float | None) -> float:
    """Smoothing factor α of the backward-Euler first-order low-pass with cutoff ``cutoff_hz``."""
    if cutoff_hz is None:
        return 1.0
    time_constant_s = 1.0 / (2.0 * math.pi * cutoff_hz)
    return dt_s / (dt_s + time_constant_s)


class _Law(NamedTuple):
    """The PID's constants for one set of gains, options and period (see :meth:`Pid.compute`)."""

    kp: float
    ki_h: float  # Ki·h [N·m/rad]
    kd: float
    alpha: float
    limit: float  # inf = unlimited
    on_measurement: bool
    anti_windup: AntiWindup  # "none" also when Ki = 0: nothing to wind up
    back_calculation_gain: float  # h / T_t


class Pid:
    """Independent PID loops on n joints (see the module docstring for the law).

    Gains, options and period may be replaced between calls (``pid.gains = ...``): the state
    carries over, so a slider change is bumpless.
    """

    def __init__(
        self,
        gains: PidGains,
        dt_s: float,
        options: PidOptions | None = None,
        n_joints: int = 1,
    ) -> None:
        if not dt_s > 0:
            raise LabError(f"dt_s must be > 0 s, got {dt_s}")
        self._gains = gains
        self._options = options if options is not None else PidOptions()
        self._dt_s = dt_s
        self._law: _Law | None = None
        self.n_joints = n_joints
        self.reset()

    @property
    def gains(self) -> PidGains:
        return self._gains

    @gains.setter
    def gains(self, gains: PidGains) -> None:
        self._gains, self._law = gains, None

    @property
    def options(self) -> PidOptions:
        return self._options

    @options.setter
    def options(self, options: PidOptions) -> None:
        self._options, self._law = options, None

    @property
    def dt_s(self) -> float:
        """Control period h [s]."""
        return self._dt_s

    @dt_s.setter
    def dt_s(self, dt_s: float) -> None:
        if not dt_s > 0:
            raise LabError(f"dt_s must be > 0 s, got {dt_s}")
        self._dt_s, self._law = dt_s, None

    def reset(self) -> None:
        """Zero the integrator and the derivative filter; forget the previous sample."""
        n = self.n_joints
        self._integral = [0.0] * n
        self._derivative = [0.0] * n
        self._previous_x = [0.0] * n  # x of the previous sample, once there is one
        self._has_previous = False
        self._zeros = [0.0] * n

    @property
    def integral_nm(self) -> np.ndarray:
        """The integrator state Ki·∫e [N·m] (a copy)."""
        return np.array(self._integral)

    def compute(
        self,
        observation: Observation,
        feedforward_nm: np.ndarray | Sequence[float] | None = None,
    ) -> Command:
        """One PID update; ``feedforward_nm`` is added before saturation (e.g. gravity).

        The joints are independent loops, computed in plain floats with the constants worked
        out once per change of gains or options: for the few joints of an arm this is several
        times faster than numpy on tiny arrays, and it runs 1000×/s. A feedforward given as a
        list of floats is used as it is (:meth:`GravityModel.torque_values
        <lab.controllers.gravity.GravityModel.torque_values>`), anything else is converted.
        """
        law = self._law or self._new_law()
        kp, ki_h, kd, alpha, limit, on_measurement, anti_windup, back_gain = law
        h, n = self._dt_s, self.n_joints
        q = observation.q.tolist()
        q_ref = observation.q_ref.tolist()
        if feedforward_nm is None:
            ff = self._zeros
        elif type(feedforward_nm) is list:
            ff = feedforward_nm
        else:
            ff = np.asarray(feedforward_nm).tolist()
        previous, integral, derivative = self._previous_x, self._integral, self._derivative
        if n == 1:
            # The loop below for the one joint of every PID in the lessons, on scalars: without
            # its lists, range and indexing this function costs ~30 % less (instructions
            # counted under valgrind), and it runs 1000×/s. Each operation is the loop's, in
            # the loop's order, so the two give the same floats (tests/test_pid.py pins it).
            error = q_ref[0] - q[0]
            x = -q[0] if on_measurement else error
            d_state = derivative[0]
            if self._has_previous:
                d_state += alpha * ((x - previous[0]) / h - d_state)
                derivative[0] = d_state
            previous[0] = x
            self._has_previous = True
            p = kp * error
            d = kd * d_state
            i = integral[0] + ki_h * error
            unsaturated = p + i + d + ff[0]
            u = -limit if unsaturated < -limit else (limit if unsaturated > limit else unsaturated)
            if u != unsaturated and anti_windup != "none":
                excess = unsaturated - u
                if anti_windup == "back_calculation":
                    i -= back_gain * excess
                elif (error > 0) == (excess > 0):
                    i = integral[0]
            integral[0] = i
            if feedforward_nm is None:
                return _new_command(
                    Command, (np.array([u]), Terms(_PID_TERMS, [p, i, d], 1), _NO_SIGNALS)
                )
            named = Terms(_PID_GRAVITY_TERMS, [p, i, d] + ff, 1)
            return _new_command(Command, (np.array([u]), named, _NO_SIGNALS))
        has_previous = self._has_previous
        tau = [0.0] * n
        terms = [0.0] * (3 * n)  # P, I, D of each joint, term after term (as Terms keeps them)
        for j in range(n):
            error = q_ref[j] - q[j]
            x = -q[j] if on_measurement else error
            if has_previous:
                derivative[j] += alpha * ((x - previous[j]) / h - derivative[j])
            previous[j] = x
            p = kp * error
            d = kd * derivative[j]
            i = integral[j] + ki_h * error  # the candidate, kept unless anti-windup acts
            unsaturated = p + i + d + ff[j]
            # sat(u) without min()/max(), which cost several times more than two comparisons.
            u = -limit if unsaturated < -limit else (limit if unsaturated > limit else unsaturated)
            if u != unsaturated and anti_windup != "none":
                excess = unsaturated - u
                if anti_windup == "back_calculation":
                    i -= back_gain * excess
                elif (error > 0) == (excess > 0):  # clamping: the error drives further in
                    i = integral[j]
            integral[j] = i
            tau[j], terms[j], terms[n + j], terms[2 * n + j] = u, p, i, d
        self._has_previous = True
        # The terms stay floats (Terms builds an array only when one is looked up): numpy
        # calls would dominate the cost of this function at 1 kHz.
        if feedforward_nm is None:
            named = Terms(_PID_TERMS, terms, n)
        else:
            named = Terms(_PID_GRAVITY_TERMS, terms + ff, n)
        return _new_command(Command, (np.array(tau), named, _NO_SIGNALS))

    def _new_law(self) -> _Law:
        """Work out (and keep) the constants of the current gains, options and period."""
        gains, options, h = self._gains, self._options, self._dt_s
        anti_windup = "none" if gains.ki == 0.0 else options.anti_windup
        self._law = _Law(
            kp=gains.kp,
            ki_h=gains.ki * h,
            kd=gains.kd,
            alpha=derivative_filter_alpha(h, options.derivative_cutoff_hz),
            limit=math.inf if options.output_limit_nm is None else options.output_limit_nm,
            on_measurement=options.derivative_on_measurement,
            anti_windup=anti_windup,
            back_calculation_gain=h / self._tracking_time_s(),
        )
        return self._law

    def _tracking_time_s(self) -> float:
        if self._options.tracking_time_s is not None:
            return self._options.tracking_time_s
        kp, ki, kd = self._gains.kp, self._gains.ki, self._gains.kd
        ti = kp / ki if ki > 0 and kp > 0 else 1.0
        td = kd / kp if kp > 0 else 0.0
        return math.sqrt(ti * td) if td > 0 else ti
