"""A piecewise quintic Hermite joint trajectory through knots of position, velocity and
acceleration."""

from __future__ import annotations

import bisect
import math

import numpy as np
from numpy.typing import ArrayLike

from lab.errors import LabError
from lab.trajectories.checks import finite_array


class JointSpline:
    """The piecewise quintic Hermite polynomial through knots (t_k, q_k, q̇_k, q̈_k).

    On each interval [t_k, t_k+1], h = t_k+1 − t_k, it is the one quintic in s = (t − t_k)/h
    matching q, q̇, q̈ at both knots, so q, q̇ and q̈ are continuous and the velocity is exactly
    the derivative of the position. It interpolates a smooth q(t) with an error of order
    h⁶ max|q⁽⁶⁾| / 46080. Before the first knot it holds q_0 at rest, after the last q_N (at
    rest: give q̇ = q̈ = 0 at the end knots for a reference without a jump).

    Args:
        times_s: Knot times [s], shape (N + 1,), increasing.
        q_rad: Positions [rad], shape (N + 1, n).
        qd_rad_s: Velocities [rad/s], shape (N + 1, n).
        qdd_rad_s2: Accelerations [rad/s²], shape (N + 1, n).
    """

    def __init__(
        self, times_s: ArrayLike, q_rad: ArrayLike, qd_rad_s: ArrayLike, qdd_rad_s2: ArrayLike
    ) -> None:
        times = finite_array(times_s, "times_s")
        if times.ndim != 1 or times.size < 2 or not np.all(np.diff(times) > 0):
            raise LabError(f"times_s must be at least two increasing times, got {times.tolist()}")
        q = finite_array(q_rad, "q_rad")
        if q.ndim != 2 or q.shape[0] != times.size:
            raise LabError(f"q_rad must have shape ({times.size}, n), got {q.shape}")
        qd = finite_array(qd_rad_s, "qd_rad_s", q.shape)
        qdd = finite_array(qdd_rad_s2, "qdd_rad_s2", q.shape)
        h = np.diff(times)[:, None]
        p0, p1 = q[:-1], q[1:]
        v0, v1 = qd[:-1] * h, qd[1:] * h
        a0, a1 = qdd[:-1] * h**2, qdd[1:] * h**2
        dp = p1 - p0
        # Monomial coefficients in s of each interval's quintic, shape (N, 6, n).
        c = np.stack(
            [
                p0,
                v0,
                a0 / 2,
                10 * dp - 6 * v0 - 4 * v1 - (3 * a0 - a1) / 2,
                -15 * dp + 8 * v0 + 7 * v1 + (3 * a0 - 2 * a1) / 2,
                6 * dp - 3 * (v0 + v1) - (a0 - a1) / 2,
            ],
            axis=1,
        )
        h3 = h[:, :, None]
        n = q.shape[1]
        # q, q̇ and q̈ of interval k in one product: [1, s, …, s⁵] @ combined[k] is (q, q̇, q̈),
        # shape (3n,) (a controller asks for all three at each instant: one product, not three).
        combined = np.zeros((len(c), 6, 3 * n))
        combined[:, :, :n] = c
        combined[:, :5, n : 2 * n] = c[:, 1:] * np.arange(1, 6)[None, :, None] / h3
        combined[:, :4, 2 * n :] = c[:, 2:] * np.array([2, 6, 12, 20])[None, :, None] / h3**2
        self._combined = combined
        self._n = n
        self._times = times.tolist()
        self._h = h[:, 0].tolist()
        self._h_array = h[:, 0]
        self.times_s, self.q_rad, self.qd_rad_s, self.qdd_rad_s2 = times, q, qd, qdd
        self._first, self._last = q[0], q[-1]
        self._zero = np.zeros(q.shape[1])
        self._zero.flags.writeable = False
        self._last_t, self._last_where = math.nan, (-1, 0.0)
        self._state_t = math.nan
        self._state: tuple[np.ndarray, np.ndarray, np.ndarray] = (
            self._first,
            self._zero,
            self._zero,
        )

    @property
    def n_joints(self) -> int:
        return int(self.q_rad.shape[1])

    def _where(self, t_s: float) -> tuple[int, float]:
        """The interval k holding t and s = (t − t_k)/h in [0, 1]; k = −1 before the first knot,
        N after the last."""
        if t_s == self._last_t:  # a controller asks for q, q̇ and q̈ at one instant
            return self._last_where
        times = self._times
        if t_s < times[0]:
            where = (-1, 0.0)
        elif t_s > times[-1]:
            where = (len(times) - 1, 0.0)
        else:
            k = min(bisect.bisect_right(times, t_s) - 1, len(self._h) - 1)
            where = (k, (t_s - times[k]) / self._h[k])
        self._last_t, self._last_where = t_s, where
        return where

    def state_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q(t) [rad], q̇(t) [rad/s], q̈(t) [rad/s²]), each shape (n,), read-only (computed once
        per instant: the simulation asks for q and q̇, the controller for q̈)."""
        if t_s == self._state_t:
            return self._state
        k, s = self._where(t_s)
        if k < 0:
            state = (self._first, self._zero, self._zero)
        elif k >= len(self._h):
            state = (self._last, self._zero, self._zero)
        else:
            s2 = s * s
            s3 = s2 * s
            row = np.array((1.0, s, s2, s3, s2 * s2, s3 * s2)) @ self._combined[k]
            row.flags.writeable = False
            n = self._n
            state = (row[:n], row[n : 2 * n], row[2 * n :])
        self._state_t, self._state = t_s, state
        return state

    def sample(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈) at each of ``times_s`` [rad, rad/s, rad/s²], each shape (N, n): the same
        floats as :meth:`state_at` at each instant (the same interval, the same s and powers of
        it, and the same vector-matrix product per instant, batched)."""
        t = np.asarray(times_s, dtype=float)
        n, knots, h = self._n, self.times_s, self._h_array
        out = np.zeros((t.size, 3 * n))
        out[t < knots[0], :n] = self._first
        out[t > knots[-1], :n] = self._last
        inside = np.flatnonzero((t >= knots[0]) & (t <= knots[-1]))
        k = np.minimum(np.searchsorted(knots, t[inside], side="right") - 1, len(h) - 1)
        s = (t[inside] - knots[k]) / h[k]
        s2 = s * s
        s3 = s2 * s
        powers = np.stack((np.ones_like(s), s, s2, s3, s2 * s2, s3 * s2), axis=1)
        out[inside] = (powers[:, None, :] @ self._combined[k])[:, 0, :]
        return out[:, :n], out[:, n : 2 * n], out[:, 2 * n :]

    def position_rad(self, t_s: float) -> np.ndarray:
        """q(t) [rad], shape (n,)."""
        return self.state_at(t_s)[0]

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        """q̇(t) [rad/s], shape (n,)."""
        return self.state_at(t_s)[1]

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        """q̈(t) [rad/s²], shape (n,)."""
        return self.state_at(t_s)[2]
