"""State-feedback controllers for the lab's simulation: full state, or through an observer.

Designs (K, L, N̄) come from :mod:`lab.state_feedback_design`; these classes run them once per control
period as :class:`~lab.controllers.base.Controller` s, in deviation variables about the
operating point (q0, τ0) the model was linearized at.
"""

from __future__ import annotations

import collections
import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lab.controllers.base import Command, Observation, Signal, Terms
from lab.linearization import LinearModel
from lab.state_feedback_design import DesignError, as_vector, shaped_matrix

FloatArray = NDArray[np.float64]


class _Gains:
    """K and N̄ of a state-feedback law, each kept as a validated array and as the nested lists
    its plain-float ``compute`` reads (set again whenever a gain is given; ``_shape`` is (n, m))."""

    _shape: tuple[int, int]

    @property
    def K(self) -> FloatArray:
        """The gain, shape (m, 2n) (a new one is validated and takes effect at once)."""
        return self._K

    @K.setter
    def K(self, value: ArrayLike) -> None:
        n, m = self._shape
        self._K = shaped_matrix("K", value, (m, 2 * n))
        self._K_rows = self._K.tolist()

    @property
    def reference_gain(self) -> FloatArray:
        """N̄, shape (m, n) (a new one is validated and takes effect at once)."""
        return self._N

    @reference_gain.setter
    def reference_gain(self, value: ArrayLike) -> None:
        n, m = self._shape
        self._N = shaped_matrix("reference_gain", value, (m, n))
        self._N_rows = self._N.tolist()


class StateFeedback(_Gains):
    """Full-state feedback about an operating point, for :class:`lab.sim.Simulation`.

    In deviation variables about ``x0 = [q0, 0]``, ``u0 = τ0``, ``r0 = q0``::

        τ = τ0 − K (x − x0) + N̄ (r − q0),    x = [q, q̇] as measured,  r = q_ref

    τ0 cancels gravity at q0, −K δx places the poles, N̄ δr scales the reference so the
    linear loop settles with zero error. Far from q0 the linear model (and this law) no
    longer describes the arm: keep steps small.

    Args:
        K: Gain, shape (m, 2n). reference_gain: N̄, shape (m, n). q0: Operating angles [rad],
        shape (n,). tau0: Operating torque [N·m], shape (m,). dt_s: Control period [s].
    """

    def __init__(
        self,
        K: ArrayLike,
        reference_gain: ArrayLike,
        q0: ArrayLike,
        tau0: ArrayLike,
        dt_s: float,
    ) -> None:
        self.q0 = as_vector("q0", q0)
        self.tau0 = as_vector("tau0", tau0)
        n, m = self.q0.size, self.tau0.size
        self._shape = (n, m)
        self.K = K
        self.reference_gain = reference_gain
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise DesignError(f"dt_s must be a control period > 0 s, got {dt_s}")
        self.dt_s = dt_s
        self._q0_list, self._tau0_list = self.q0.tolist(), self.tau0.tolist()
        self._one_joint = n == m == 1

    def reset(self) -> None:
        """Nothing to forget: the law is static."""

    def compute(self, observation: Observation) -> Command:
        # Plain floats: numpy costs more per call than this arithmetic on 1-4 elements (see
        # ObserverStateFeedback.compute); numpy's result to the last bit for one joint (a dot
        # product), within 1e-12 for more (see _product).
        q0, tau0 = self._q0_list, self._tau0_list
        if self._one_joint:
            (k_q, k_qd), n_bar = self._K_rows[0], self._N_rows[0][0]
            feedback = -(k_q * (observation.q.item() - q0[0]) + k_qd * observation.qd.item())
            reference = n_bar * (observation.q_ref.item() - q0[0])
            terms = [tau0[0], feedback, reference]
            return Command(np.array([tau0[0] + (feedback + reference)]), Terms(_TERMS, terms, 1))
        dx = _minus(observation.q.tolist(), q0) + observation.qd.tolist()
        feedback = [-value for value in _product(self._K_rows, dx)]
        reference = _product(self._N_rows, _minus(observation.q_ref.tolist(), q0))
        tau = [t + (f + r) for t, f, r in zip(tau0, feedback, reference, strict=True)]
        return Command(np.array(tau), Terms(_TERMS, tau0 + feedback + reference, len(tau)))


class EstimateHistory(NamedTuple):
    """The observer's estimates, one per control period.

    Attributes:
        t_s: Times [s], shape (N,).
        x_hat: Estimated state ``[q̂, q̂̇]`` [rad, rad/s], shape (N, 2n).
    """

    t_s: FloatArray
    x_hat: FloatArray


class ObserverStateFeedback(_Gains):
    """State feedback on the state a discrete Luenberger observer estimates from q alone.

    With the plant sampled at the control period h (Φ, Γ from
    :meth:`LinearModel.discrete_matrices`), in deviation variables about the operating point::

        δu_k   = −K δx̂_k + N̄ (r_k − q0)                  (δx_k as measured if use_true_state)
        δx̂_{k+1} = Φ δx̂_k + Γ δu_k + L (q_k − q0 − C δx̂_k)     (prediction form)

    so the estimation error obeys ``e_{k+1} = (Φ − L C) e_k``: design L on the discrete model,
    e.g. ``observer_gain(Φ, C, discrete_poles(s_poles, h), domain="discrete")``. The estimate
    starts at the operating point. The observer ignores the measured q̇; ``use_true_state``
    feeds the measured [q, q̇] to K instead (the observer still runs, for comparison).

    Each command carries the estimate used at that instant as the signals ``q_hat`` [rad] and
    ``qd_hat`` [rad/s], shape (n,) each (see :attr:`signals`): the simulation records them.

    Args:
        plant: The linear model (``output="position"``). K: shape (m, 2n). L: shape (2n, n).
        reference_gain: N̄, shape (m, n). dt_s: Control period [s], a whole number of model
        timesteps. use_true_state: Feed the measured state instead of the estimate.
        history_length: Estimates kept for :meth:`history` (the newest).
    """

    def __init__(
        self,
        plant: LinearModel,
        K: ArrayLike,
        L: ArrayLike,
        reference_gain: ArrayLike,
        dt_s: float,
        *,
        use_true_state: bool = False,
        history_length: int = 100_000,
    ) -> None:
        n_states, m = plant.n_states, plant.n_inputs
        n = n_states // 2
        if plant.C.shape != (n, n_states):
            raise DesignError(
                f"the observer measures positions only: linearise with output='position' "
                f"(C of shape ({n}, {n_states})), got C of shape {plant.C.shape}"
            )
        self._shape = (n, m)
        Phi, Gamma = plant.discrete_matrices(dt_s)
        self._Phi_rows, self._Gamma_rows = Phi.tolist(), Gamma.tolist()
        self._C_rows = plant.C.tolist()
        self.K = K
        self.L = L
        self.reference_gain = reference_gain
        self.q0, self.tau0, self._x0 = plant.q0[:n], plant.tau0, plant.x0
        self._q0_list, self._tau0_list = self.q0.tolist(), self.tau0.tolist()
        self._x0_list = self._x0.tolist()
        self.dt_s = dt_s
        self.use_true_state = use_true_state
        self._n = n
        self._one_joint = n == m == 1
        #: The estimate, recorded every control period by the simulation.
        self.signals = (
            Signal("q_hat", "rad", n, "the observer's estimate of the joint angles"),
            Signal("qd_hat", "rad/s", n, "the observer's estimate of the joint velocities"),
        )
        self._history: collections.deque[tuple[float, list[float]]]
        self._history = collections.deque(maxlen=history_length)
        self.reset()

    @property
    def L(self) -> FloatArray:
        """The observer gain, shape (2n, n) (a new one is validated and takes effect at once)."""
        return self._L

    @L.setter
    def L(self, value: ArrayLike) -> None:
        n, _ = self._shape
        self._L = shaped_matrix("L", value, (2 * n, n))
        self._L_rows = self._L.tolist()

    @property
    def estimate(self) -> FloatArray:
        """The estimate ``[q̂, q̂̇]`` used at the latest control instant (a copy)."""
        return self._x0 + np.array(self._used_estimate)

    def history(self) -> EstimateHistory:
        """Every recorded estimate since the last reset (at most ``history_length``)."""
        n_states = self._x0.size
        if not self._history:
            return EstimateHistory(np.zeros(0), np.zeros((0, n_states)))
        times, states = zip(*self._history, strict=True)
        return EstimateHistory(np.array(times), self._x0 + np.array(states))

    def reset(self) -> None:
        """Estimate back at the operating point; history cleared."""
        self._dx_hat = [0.0] * self._x0.size
        self._used_estimate = self._dx_hat
        self._history.clear()

    def compute(self, observation: Observation) -> Command:
        # Plain floats on nested lists: a period cost ~17 µs as eight numpy calls on arrays of
        # one to four elements; one joint's, written out in scalars, ~3 µs. The formula and
        # its order of operations are numpy's, term by term: only the products of more than
        # one row (Φ x̂) can differ from numpy's in the last bit (OpenBLAS's gemv fuses
        # multiply-adds), tests/test_state_feedback_floats.py bounds that at 1e-12.
        if self._one_joint:
            return self._compute_one_joint(observation)
        q0, tau0, n = self._q0_list, self._tau0_list, self._n
        dx_hat = self._dx_hat
        dy = _minus(observation.q.tolist(), q0)
        dx = dy + observation.qd.tolist() if self.use_true_state else dx_hat
        feedback = [-value for value in _product(self._K_rows, dx)]
        reference = _product(self._N_rows, _minus(observation.q_ref.tolist(), q0))
        du = [f + r for f, r in zip(feedback, reference, strict=True)]
        self._used_estimate = dx_hat
        self._history.append((observation.t_s, dx_hat))
        innovation = _minus(dy, _product(self._C_rows, dx_hat))
        self._dx_hat = [
            a + b + c
            for a, b, c in zip(
                _product(self._Phi_rows, dx_hat),
                _product(self._Gamma_rows, du),
                _product(self._L_rows, innovation),
                strict=True,
            )
        ]
        tau = [t + u for t, u in zip(tau0, du, strict=True)]
        terms = Terms(_TERMS, tau0 + feedback + reference, len(tau))
        x_hat = [x0 + x for x0, x in zip(self._x0_list, dx_hat, strict=True)]
        return Command(np.array(tau), terms, {"q_hat": x_hat[:n], "qd_hat": x_hat[n:]})

    def _compute_one_joint(self, observation: Observation) -> Command:
        """:meth:`compute` for one joint and one input: the same operations, in scalars."""
        q0, tau0 = self._q0_list[0], self._tau0_list[0]
        dx_hat = self._dx_hat
        e_q, e_qd = dx_hat
        dy = observation.q.item() - q0
        x_q, x_qd = (dy, observation.qd.item()) if self.use_true_state else dx_hat
        (k_q, k_qd), n_bar = self._K_rows[0], self._N_rows[0][0]
        feedback = -(k_q * x_q + k_qd * x_qd)
        reference = n_bar * (observation.q_ref.item() - q0)
        du = feedback + reference
        self._used_estimate = dx_hat
        self._history.append((observation.t_s, dx_hat))
        ((c_q, c_qd),) = self._C_rows
        innovation = dy - (c_q * e_q + c_qd * e_qd)
        (phi_11, phi_12), (phi_21, phi_22) = self._Phi_rows
        (gamma_1,), (gamma_2,) = self._Gamma_rows
        (l_1,), (l_2,) = self._L_rows
        self._dx_hat = [
            phi_11 * e_q + phi_12 * e_qd + gamma_1 * du + l_1 * innovation,
            phi_21 * e_q + phi_22 * e_qd + gamma_2 * du + l_2 * innovation,
        ]
        x0_q, x0_qd = self._x0_list
        terms = Terms(_TERMS, [tau0, feedback, reference], 1)
        signals = {"q_hat": [x0_q + e_q], "qd_hat": [x0_qd + e_qd]}
        return Command(np.array([tau0 + du]), terms, signals)


#: The command terms, in the order :class:`Terms` keeps them.
_TERMS = ("tau0", "feedback", "reference")


def _minus(x: list[float], y: list[float]) -> list[float]:
    """x − y, element by element."""
    return [a - b for a, b in zip(x, y, strict=True)]


def _product(rows: list[list[float]], x: list[float]) -> list[float]:
    """The matrix (as rows) times the vector x, each row summed left to right from 0.

    For one row that is numpy's product to the last bit; for more rows numpy calls OpenBLAS's
    gemv, whose fused multiply-adds can round the last bit differently."""
    out = []
    for row in rows:
        total = 0.0
        for a, b in zip(row, x, strict=True):
            total += a * b
        out.append(total)
    return out


# -- validation ------------------------------------------------------------------------------------
