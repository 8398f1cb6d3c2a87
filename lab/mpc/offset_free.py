"""Offset-free tracking: estimate a constant input disturbance, then aim at the steady state
that holds the reference against it.

The model the MPC predicts with is ``x_{k+1} = A x_k + B (u_k + d)`` with d constant: a load
torque, a gravity torque the linearisation gets wrong, a payload. With the state measured, the
one-step prediction error ``e_k = x_k − (A x_{k−1} + B (u_{k−1} + d̂))`` is ``B (d − d̂)`` if the
model is right, so

    d̂ ← d̂ + λ B⁺ e_k          (B⁺ the least-squares inverse; the error decays as (1 − λ)^k)

Given d̂ and the reference r (the tracked angles), the steady state (x_s, u_s) solves

    [A − I  B] [x_s]   [−B d̂]
    [  C    0] [u_s] = [  r  ]

and the MPC's cost is measured from it. At rest the prediction error is zero only if d̂ = d,
and then x = x_s, so C x = r: no steady-state error, whatever the constant disturbance (the
standard disturbance-model scheme of Muske & Badgwell and Pannocchia & Rawlings).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.linalg.lapack
from numpy.typing import ArrayLike, NDArray

from lab.mpc.problem import MpcError

FloatArray = NDArray[np.float64]


class DisturbanceEstimator:
    """The input-disturbance estimate d̂ from one-step prediction errors (module docstring).

    Args:
        A, B: The sampled model over one MPC period, shapes (nx, nx), (nx, nu).
        gain: λ in (0, 1]: the fraction of the implied disturbance taken each period.
    """

    def __init__(self, A: ArrayLike, B: ArrayLike, gain: float) -> None:
        if not (math.isfinite(gain) and 0 < gain <= 1):
            raise MpcError(f"the disturbance estimator's gain must lie in (0, 1], got {gain}")
        self.A, self.B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
        self._B_pinv = np.linalg.pinv(self.B)
        self.gain = gain
        self.reset()

    def reset(self) -> None:
        """d̂ = 0 and no previous sample."""
        self.estimate = np.zeros(self.B.shape[1])
        self._previous: tuple[FloatArray, FloatArray] | None = None

    def update(self, x: ArrayLike) -> FloatArray:
        """Take the state measured now (deviation); returns the new d̂ (a copy)."""
        x_now = np.asarray(x, dtype=float)
        if self._previous is not None:
            x_before, u_before = self._previous
            predicted = self.A @ x_before + self.B @ (u_before + self.estimate)
            self.estimate = self.estimate + self.gain * (self._B_pinv @ (x_now - predicted))
        self._x_now = x_now
        return self.estimate.copy()

    def applied(self, u: ArrayLike) -> None:
        """Record the input (deviation) applied from the latest measured state on."""
        self._previous = (self._x_now, np.asarray(u, dtype=float).copy())


class SteadyStateTarget:
    """(x_s, u_s) holding the tracked outputs ``C x`` at r against d (module docstring).

    Args:
        A, B: The sampled model, shapes (nx, nx), (nx, nu).
        C: The tracked outputs, shape (nu, nx) (as many as inputs: the angles).

    Raises:
        MpcError: If the shapes do not fit or no steady state holds every r (the plant has a
            zero at z = 1).
    """

    def __init__(self, A: ArrayLike, B: ArrayLike, C: ArrayLike) -> None:
        A_, B_, C_ = (np.asarray(M, dtype=float) for M in (A, B, C))
        nx, nu = B_.shape
        if C_.shape != (nu, nx) or A_.shape != (nx, nx):
            raise MpcError(f"need A ({nx}, {nx}) and C ({nu}, {nx}), got {A_.shape}, {C_.shape}")
        self._B, self._nx = B_, nx
        system = np.block([[A_ - np.eye(nx), B_], [C_, np.zeros((nu, nu))]])
        if np.linalg.matrix_rank(system) < nx + nu:
            raise MpcError("no steady state holds every reference: the plant has a zero at z = 1")
        self._lu, self._pivots = scipy.linalg.lu_factor(system)
        # LAPACK's getrs, the routine scipy.linalg.lu_solve calls, called directly: the same
        # floats, without lu_solve's ~110 µs of batching and checking around a 1 µs solve (it
        # runs at every MPC instant).
        (self._getrs,) = scipy.linalg.lapack.get_lapack_funcs(("getrs",), (self._lu,))

    def solve(self, r: ArrayLike, disturbance: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``(x_s, u_s)`` for the reference r (deviation) and the disturbance d.

        Raises:
            ValueError: If r or d holds NaN or infinity (as ``scipy.linalg.lu_solve`` does).
        """
        right = np.concatenate([-self._B @ np.asarray(disturbance, dtype=float), np.asarray(r)])
        right = np.asarray_chkfinite(right, dtype=float)
        solution, info = self._getrs(self._lu, self._pivots, right)
        if info != 0:  # pragma: no cover - only a malformed call reaches this
            raise ValueError(f"LAPACK getrs: illegal value in argument {-info}")
        return solution[: self._nx], solution[self._nx :]
