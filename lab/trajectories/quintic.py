"""The quintic blend and the rest-to-rest point-to-point trajectory built on it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lab.trajectories.checks import finite_array, finite_number, joint_vector, positive_number


def quintic_blend(tau: float) -> tuple[float, float, float, float]:
    """The quintic blend s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ at τ clamped to [0, 1]: s, ds/dτ, d²s/dτ²
    and ∫₀^τ s dτ. It rises from 0 to 1 with zero slope and curvature at both ends."""
    tau = 0.0 if tau < 0.0 else (1.0 if tau > 1.0 else tau)
    return (
        tau**3 * (10 + tau * (-15 + 6 * tau)),
        30 * (tau * (1 - tau)) ** 2,
        60 * tau * (1 - tau) * (1 - 2 * tau),
        tau**4 * (2.5 + tau * (-3 + tau)),
    )


@dataclass(frozen=True, eq=False)
class Quintic:
    """Rest-to-rest point to point: q(t) = q₀ + (q₁ − q₀) s(τ), τ = (t − t₀) / T clipped to [0, 1],

        s(τ) = 10 τ³ − 15 τ⁴ + 6 τ⁵,   ṡ = 30 τ² (1 − τ)² / T,   s̈ = 60 τ (1 − τ)(1 − 2τ) / T²

    so velocity and acceleration are zero at both ends; q₀ is held before t₀, q₁ after t₀ + T.

    Attributes:
        start_rad: q₀ [rad], shape (n,).
        end_rad: q₁ [rad], shape (n,).
        duration_s: T [s], > 0.
        start_time_s: t₀ [s].
    """

    start_rad: np.ndarray
    end_rad: np.ndarray
    duration_s: float
    start_time_s: float = 0.0
    _delta: np.ndarray = field(init=False, repr=False)
    _zero: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        start = joint_vector(self.start_rad, "start_rad")
        object.__setattr__(self, "start_rad", start)
        object.__setattr__(self, "end_rad", finite_array(self.end_rad, "end_rad", start.shape))
        object.__setattr__(self, "duration_s", positive_number(self.duration_s, "duration_s"))
        object.__setattr__(self, "start_time_s", finite_number(self.start_time_s, "start_time_s"))
        object.__setattr__(self, "_delta", self.end_rad - start)
        zero = np.zeros_like(start)
        zero.flags.writeable = False
        object.__setattr__(self, "_zero", zero)

    @property
    def peak_velocity_rad_s(self) -> np.ndarray:
        """max |q̇| = 15/8 · |Δq| / T [rad/s], shape (n,), reached at τ = 1/2."""
        return 15.0 / 8.0 * np.abs(self._delta) / self.duration_s

    @property
    def peak_acceleration_rad_s2(self) -> np.ndarray:
        """max |q̈| = 10/√3 · |Δq| / T² [rad/s²], shape (n,), reached at τ = 1/2 ∓ √3/6."""
        return 10.0 / math.sqrt(3.0) * np.abs(self._delta) / self.duration_s**2

    def _tau(self, t_s: float) -> float:
        return (t_s - self.start_time_s) / self.duration_s

    def sample(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈) at each of ``times_s`` [rad, rad/s, rad/s²], each shape (N, n): the same
        floats as the methods below at each instant (the blend is evaluated by
        :func:`quintic_blend` itself: numpy's ``x ** 2`` is a multiplication, Python's a
        ``pow``, and the two can differ in the last bit)."""
        tau = (np.asarray(times_s, dtype=float) - self.start_time_s) / self.duration_s
        moving = (tau > 0.0) & (tau < 1.0)
        blend = np.array([quintic_blend(x)[:3] for x in tau[moving].tolist()]).reshape(-1, 3)
        shape = (tau.size, self.start_rad.size)
        q = np.where((tau >= 1.0)[:, None], self.end_rad, self.start_rad) * np.ones(shape)
        qd, qdd = np.zeros(shape), np.zeros(shape)
        q[moving] = self.start_rad + self._delta * blend[:, :1]
        qd[moving] = self._delta * (blend[:, 1:2] / self.duration_s)
        qdd[moving] = self._delta * (blend[:, 2:3] / self.duration_s**2)
        return q, qd, qdd

    def position_rad(self, t_s: float) -> np.ndarray:
        """q(t) [rad], shape (n,)."""
        tau = self._tau(t_s)
        if tau <= 0.0:
            return self.start_rad
        if tau >= 1.0:
            return self.end_rad
        return self.start_rad + self._delta * quintic_blend(tau)[0]

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        """q̇(t) [rad/s], shape (n,)."""
        tau = self._tau(t_s)
        if tau <= 0.0 or tau >= 1.0:
            return self._zero
        return self._delta * (quintic_blend(tau)[1] / self.duration_s)

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        """q̈(t) [rad/s²], shape (n,)."""
        tau = self._tau(t_s)
        if tau <= 0.0 or tau >= 1.0:
            return self._zero
        return self._delta * (quintic_blend(tau)[2] / self.duration_s**2)
