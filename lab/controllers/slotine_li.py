"""Slotine and Li's adaptive tracking law on an arm whose dynamics are linear in its parameters.

With the dynamics written as M(q) q̈ + C(q, q̇) q̇ + g(q) + B q̇ = Y(q, q̇, q̇, q̈) θ (see
:mod:`lab.regressor`) and **Slotine and Li's convention** for the error, e = q − q_d (the lab's
other tracking laws use q_d − q), the law is::

    q̇_r = q̇_d − Λ e,   q̈_r = q̈_d − Λ ė          (the reference velocity and acceleration)
    s = q̇ − q̇_r = ė + Λ e                        (the sliding variable)
    τ = Y(q, q̇, q̇_r, q̈_r) θ̂ − K_D s
    θ̂̇ = −Γ Yᵀ s                                  (projected onto θ̂ ≥ θ_min when asked)

Subtracting the plant from the law gives M ṡ + (C + B + K_D) s = Y θ̃ with θ̃ = θ̂ − θ, and with

    V = ½ sᵀ M s + ½ θ̃ᵀ Γ⁻¹ θ̃,   V̇ = −sᵀ (B + K_D) s ≤ 0

(Ṁ − 2C skew-symmetric cancels ½ sᵀ Ṁ s against sᵀ C s; the adaptive law cancels sᵀ Y θ̃). So
s → 0 (Barbalat), hence e → 0 through ė + Λ e = s, whatever θ̂ does; θ̂ → θ only if Y(t) along
the trajectory is persistently exciting. Projection clips θ̂ to the box θ̂ ≥ θ_min after each
update: with a diagonal Γ that is the projection in Γ⁻¹'s metric, so V still does not increase
whenever the true θ lies in the box (the lab keeps the masses, first moments and inertias above a
floor, the damping ≥ 0).

The law is discretised at the control period h: θ̂ ← θ̂ − h Γ Yᵀ s after τ is computed from the
current θ̂. Γ = γ diag(σ_i²) with σ_i a scale per parameter (the initial guess of each), so that
one γ [1/J] adapts every parameter at the same relative rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lab.controllers.base import Command, Observation, Signal, Terms
from lab.controllers.computed_torque import Trajectory
from lab.errors import LabError
from lab.regressor import PlanarArmGeometry, regressor_rows

_new_command = tuple.__new__


@dataclass(frozen=True)
class SlotineLiGains:
    """The law's gains, each > 0 except γ ≥ 0 (0 = no adaptation: a fixed model).

    Attributes:
        lambda_: Λ [1/s], the sliding surface's slope: on s = 0 the error decays as e^(−Λt).
        kd: K_D [N·m·s/rad], the damping on s (the same on every joint).
        gamma: γ [1/J], the adaptation gain: Γ = γ diag(σ_i²).
        projection: Clip θ̂ to θ̂ ≥ θ_min after each update.
    """

    lambda_: float
    kd: float
    gamma: float
    projection: bool = True

    def __post_init__(self) -> None:
        for name in ("lambda_", "kd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise LabError(f"{name} must be a finite value > 0, got {value}")
        if not (math.isfinite(self.gamma) and self.gamma >= 0):
            raise LabError(f"gamma must be a finite value >= 0, got {self.gamma}")


class SlotineLi:
    """τ = Y(q, q̇, q̇_r, q̈_r) θ̂ − K_D s with θ̂̇ = −Γ Yᵀ s (see the module docstring).

    Reads q_d, q̇_d from the observation and q̈_d from ``trajectory``. Terms: ``"model"``
    (Y θ̂) and ``"feedback"`` (−K_D s). Signals: ``"error"`` (e = q − q_d [rad], Slotine and
    Li's sign), ``"s"`` [rad/s] and ``"theta_hat"`` (θ̂ after this period's update).

    Args:
        geometry: The arm's lengths and gravity (known: only the masses are adapted).
        theta0: The initial estimate θ̂(0), shape (p,).
        gains: Λ, K_D, γ and whether to project.
        trajectory: Where q̈_d is read.
        dt_s: The control period h [s].
        theta_min: The projection's floor per parameter, shape (p,).
        scale: σ_i, shape (p,), each > 0: Γ = γ diag(σ²).
    """

    term_names = ("model", "feedback")

    def __init__(
        self,
        geometry: PlanarArmGeometry,
        theta0: np.ndarray,
        gains: SlotineLiGains,
        trajectory: Trajectory,
        dt_s: float,
        theta_min: np.ndarray,
        scale: np.ndarray,
    ) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise LabError(f"dt_s must be > 0 s, got {dt_s}")
        self.theta0 = np.array(theta0, dtype=float)
        p = self.theta0.size
        self.theta_min = np.array(theta_min, dtype=float)
        self.scale = np.array(scale, dtype=float)
        self._floor = self.theta_min.tolist()
        if p != 6 or self.theta_min.shape != (p,) or self.scale.shape != (p,):
            raise LabError("theta0, theta_min and scale need the 6 parameters of lab.regressor")
        if np.any(self.scale <= 0):
            raise LabError(f"every scale must be > 0, got {self.scale.tolist()}")
        self.geometry = geometry
        self.trajectory = trajectory
        self.dt_s = dt_s
        self.n_joints = 2
        self.gains = gains
        self.signals = (
            Signal("error", "rad", 2, "Tracking error e = q − q_d (Slotine and Li's sign)"),
            Signal("s", "rad/s", 2, "Sliding variable s = ė + Λe of each joint"),
            Signal("theta_hat", "SI", p, "The parameter estimates θ̂ (units of lab.regressor)"),
        )
        self.reset()

    @property
    def gains(self) -> SlotineLiGains:
        return self._gains

    @gains.setter
    def gains(self, gains: SlotineLiGains) -> None:
        """New gains, live: θ̂ carries over."""
        self._gains = gains
        self._gamma_list = (gains.gamma * self.scale**2).tolist()

    @property
    def theta_hat(self) -> np.ndarray:
        """θ̂ now (a copy), shape (p,)."""
        return np.array(self._theta)

    def reset(self) -> None:
        """Back to θ̂ = θ̂(0)."""
        self._theta: list[float] = self.theta0.tolist()

    def compute(self, observation: Observation) -> Command:
        """τ from the current θ̂, then θ̂'s update (in floats: it runs 1000×/s)."""
        gains = self._gains
        lam, kd, h = gains.lambda_, gains.kd, self.dt_s
        q1, q2 = observation.q.tolist()
        qd1, qd2 = observation.qd.tolist()
        r1, r2 = observation.q_ref.tolist()
        rd1, rd2 = observation.qd_ref.tolist()
        add1, add2 = self.trajectory.acceleration_rad_s2(observation.t_s).tolist()
        e1, e2 = q1 - r1, q2 - r2
        ed1, ed2 = qd1 - rd1, qd2 - rd2
        s1, s2 = ed1 + lam * e1, ed2 + lam * e2
        row1, row2 = regressor_rows(
            self.geometry,
            q1,
            q2,
            qd1,
            qd2,
            rd1 - lam * e1,
            rd2 - lam * e2,
            add1 - lam * ed1,
            add2 - lam * ed2,
        )
        theta, gamma = self._theta, self._gamma_list
        # Y θ̂ and θ̂ − h Γ Yᵀ s over the six parameters, unrolled (the loop's overhead costs more).
        t0, t1, t2, t3, t4, t5 = theta
        y10, y11, y12, y13, y14, y15 = row1
        y20, y21, y22, y23, y24, y25 = row2
        model1 = y10 * t0 + y11 * t1 + y12 * t2 + y13 * t3 + y14 * t4 + y15 * t5
        model2 = y20 * t0 + y21 * t1 + y22 * t2 + y23 * t3 + y24 * t4 + y25 * t5
        hs1, hs2 = h * s1, h * s2
        new = [
            t0 - gamma[0] * (y10 * hs1 + y20 * hs2),
            t1 - gamma[1] * (y11 * hs1 + y21 * hs2),
            t2 - gamma[2] * (y12 * hs1 + y22 * hs2),
            t3 - gamma[3] * (y13 * hs1 + y23 * hs2),
            t4 - gamma[4] * (y14 * hs1 + y24 * hs2),
            t5 - gamma[5] * (y15 * hs1 + y25 * hs2),
        ]
        if gains.projection:
            new = [t if t > low else low for t, low in zip(new, self._floor, strict=True)]
        self._theta = new
        feedback1, feedback2 = -kd * s1, -kd * s2
        terms = Terms(self.term_names, [model1, model2, feedback1, feedback2], 2)
        signals = {"error": [e1, e2], "s": [s1, s2], "theta_hat": new}
        tau = np.array((model1 + feedback1, model2 + feedback2))
        return _new_command(Command, (tau, terms, signals))
