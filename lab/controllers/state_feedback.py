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

from lab.controllers.base import Command, Observation, Signal
from lab.linearization import LinearModel
from lab.state_feedback_design import DesignError, as_vector, shaped_matrix

FloatArray = NDArray[np.float64]


class StateFeedback:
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
        self.K = shaped_matrix("K", K, (m, 2 * n))
        self.reference_gain = shaped_matrix("reference_gain", reference_gain, (m, n))
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise DesignError(f"dt_s must be a control period > 0 s, got {dt_s}")
        self.dt_s = dt_s

    def reset(self) -> None:
        """Nothing to forget: the law is static."""

    def compute(self, observation: Observation) -> Command:
        dq = observation.q - self.q0
        feedback = -(self.K @ np.concatenate([dq, observation.qd]))
        reference = self.reference_gain @ (observation.q_ref - self.q0)
        terms = {"tau0": self.tau0, "feedback": feedback, "reference": reference}
        return Command(self.tau0 + (feedback + reference), terms)


class EstimateHistory(NamedTuple):
    """The observer's estimates, one per control period.

    Attributes:
        t_s: Times [s], shape (N,).
        x_hat: Estimated state ``[q̂, q̂̇]`` [rad, rad/s], shape (N, 2n).
    """

    t_s: FloatArray
    x_hat: FloatArray


class ObserverStateFeedback:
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
        self._Phi, self._Gamma = plant.discrete_matrices(dt_s)
        self._C = plant.C
        self.K = shaped_matrix("K", K, (m, n_states))
        self.L = shaped_matrix("L", L, (n_states, n))
        self.reference_gain = shaped_matrix("reference_gain", reference_gain, (m, n))
        self.q0, self.tau0, self._x0 = plant.q0[:n], plant.tau0, plant.x0
        self.dt_s = dt_s
        self.use_true_state = use_true_state
        self._n = n
        #: The estimate, recorded every control period by the simulation.
        self.signals = (
            Signal("q_hat", "rad", n, "the observer's estimate of the joint angles"),
            Signal("qd_hat", "rad/s", n, "the observer's estimate of the joint velocities"),
        )
        self._history: collections.deque[tuple[float, FloatArray]]
        self._history = collections.deque(maxlen=history_length)
        self.reset()

    @property
    def estimate(self) -> FloatArray:
        """The estimate ``[q̂, q̂̇]`` used at the latest control instant (a copy)."""
        return self._x0 + self._used_estimate

    def history(self) -> EstimateHistory:
        """Every recorded estimate since the last reset (at most ``history_length``)."""
        n_states = self._x0.size
        if not self._history:
            return EstimateHistory(np.zeros(0), np.zeros((0, n_states)))
        times, states = zip(*self._history, strict=True)
        return EstimateHistory(np.array(times), self._x0 + np.array(states))

    def reset(self) -> None:
        """Estimate back at the operating point; history cleared."""
        self._dx_hat = np.zeros(self._x0.size)
        self._used_estimate = self._dx_hat
        self._history.clear()

    def compute(self, observation: Observation) -> Command:
        dx_hat = self._dx_hat
        dy = observation.q - self.q0
        dx = np.concatenate([dy, observation.qd]) if self.use_true_state else dx_hat
        feedback = -(self.K @ dx)
        reference = self.reference_gain @ (observation.q_ref - self.q0)
        du = feedback + reference
        self._used_estimate = dx_hat
        self._history.append((observation.t_s, dx_hat))
        innovation = dy - self._C @ dx_hat
        self._dx_hat = self._Phi @ dx_hat + self._Gamma @ du + self.L @ innovation
        terms = {"tau0": self.tau0, "feedback": feedback, "reference": reference}
        x_hat, n = self._x0 + dx_hat, self._n
        return Command(self.tau0 + du, terms, {"q_hat": x_hat[:n], "qd_hat": x_hat[n:]})


# -- validation ------------------------------------------------------------------------------------
