"""Model-based tracking controllers: PD + gravity, PD + feedforward, computed torque, robust.

With the tracking error e = q_d − q, ė = q̇_d − q̇ and the believed model M̂, Ĉ, ĝ (a
:class:`~lab.dynamics.RigidBodyDynamics`), the four laws are::

    PdGravity              τ = Kp e + Kd ė + ĝ(q)
    PdFeedforward          τ = Kp e + Kd ė + M̂(q) q̈_d + Ĉ(q, q̇) q̇_d + ĝ(q)
    ComputedTorque         τ = M̂(q) (q̈_d + Kd ė + Kp e) + Ĉ(q, q̇) q̇ + ĝ(q)
    RobustComputedTorque   τ = M̂(q) (q̈_d + Kd ė + Kp e + u_r) + Ĉ(q, q̇) q̇ + ĝ(q),
                           u_r = ρ sat(s / φ),   s = ė + Λ e

For the PD laws Kp [N·m/rad] and Kd [N·m·s/rad] are torques; for computed torque they are the
outer loop's Kp [1/s²] and Kd [1/s]: with a perfect model the plant becomes n decoupled double
integrators q̈ = v and every joint's error obeys ë + Kd ė + Kp e = 0 (ωn = √Kp, ζ = Kd / (2√Kp);
:func:`critically_damped_kd` gives ζ = 1).

Robust term (Slotine–Li boundary layer, per joint). With a model error the closed loop is
ë + Kd ė + Kp e = −(u_r + η), with η = (M⁻¹M̂ − 1) v + M⁻¹(ĥ − h) the acceleration the model
gets wrong (h = C q̇ + g + the damping the model lacks, v the outer loop's acceleration). Slotine
and Li write s̃ = q̃̇ + Λ q̃ with q̃ = q − q_d and u_r = −ρ sat(s̃/φ); with our e = q_d − q that
is s = −s̃ and u_r = +ρ sat(s/φ), which lowers ṡ where s > 0 and raises it where s < 0: it
pushes the error down. Choose Λ a root of λ² − Kd λ + Kp = 0 (for Kd = 2√Kp: Λ = √Kp); then
Kd = Λ + K, Kp = K Λ and the loop on s is first order::

    ṡ = −K s − ρ sat(s/φ) − η

so if |η_i| ≤ ρ_i every s_i enters the layer |s_i| ≤ φ_i and stays; inside it the gain is
K + ρ/φ, |s| ≲ |η| / (K + ρ/φ) and e follows s through ė + Λ e = s. A thinner layer (small φ)
tracks more tightly and tends to sliding mode, sat → sign; sampled every h the layer holds only
while (K + ρ/φ) h < 2, and beyond it u_r switches sign period after period: chattering.
(Spong's form uses the vector w = Bᵀ P ẽ and u_r = −ρ w / ‖w‖ instead.)

The controllers read q_d, q̇_d from the observation (the simulation's reference) and q̈_d from
their ``trajectory``: give them the same reference the simulation tracks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from lab.controllers.base import Command, Observation, Signal, Terms
from lab.dynamics import RigidBodyDynamics
from lab.errors import LabError

#: Builds a Command without NamedTuple's Python-level ``__new__`` (one is built 1000×/s).
_new_command = tuple.__new__

Gain = float | Sequence[float] | np.ndarray


class Trajectory(Protocol):
    """Where a tracking controller reads q̈_d: any :class:`lab.sim.reference.Reference` is one
    (declared here, so that the controllers do not import the simulation layer above them)."""

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        """q̈_d(t) [rad/s²], shape (n,)."""
        ...


def critically_damped_kd(kp: Gain) -> float | np.ndarray:
    """Kd = 2√Kp: critical damping (ζ = 1) of ë + Kd ė + Kp e = 0, scalar or per joint.

    This is the computed-torque outer loop's Kd [1/s] for Kp [1/s²]; for a PD torque law on a
    joint of inertia I the critical Kd is 2√(Kp I) instead.
    """
    kp_array = np.asarray(kp, dtype=float)
    if np.any(~np.isfinite(kp_array)) or np.any(kp_array <= 0):
        raise LabError(f"kp must be > 0, got {kp}")
    kd = 2.0 * np.sqrt(kp_array)
    return float(kd) if kd.ndim == 0 else kd


@dataclass(frozen=True)
class TrackingGains:
    """Kp and Kd, the same on every joint (a float) or per joint (n values), each > 0.

    Attributes:
        kp: Stiffness: [N·m/rad] for the PD laws, [1/s²] for computed torque.
        kd: Damping: [N·m·s/rad] for the PD laws, [1/s] for computed torque.
    """

    kp: Gain
    kd: Gain

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            _check_gain(name, getattr(self, name), strictly_positive=True)


@dataclass(frozen=True)
class RobustGains:
    """The robust term u_r = ρ sat(s/φ), s = ė + Λ e; each a float or per joint (n values).

    Attributes:
        rho: ρ ≥ 0 [rad/s²], the bound on the acceleration the model gets wrong (0: no term).
        lam: Λ > 0 [1/s], the sliding surface's slope (the error decays as e^(−Λt) on it);
            √Kp for a critically damped outer loop (see the module docstring).
        phi: φ > 0 [rad/s], the boundary layer's half-width (small: sliding mode, chattering).
    """

    rho: Gain
    lam: Gain
    phi: Gain

    def __post_init__(self) -> None:
        _check_gain("rho", self.rho, strictly_positive=False)
        _check_gain("lam", self.lam, strictly_positive=True)
        _check_gain("phi", self.phi, strictly_positive=True)


def _check_gain(name: str, value: Gain, strictly_positive: bool) -> None:
    array = np.asarray(value, dtype=float)
    bound = "> 0" if strictly_positive else ">= 0"
    bad = array <= 0 if strictly_positive else array < 0
    if array.ndim > 1 or np.any(~np.isfinite(array)) or np.any(bad):
        raise LabError(f"{name} must be a finite value {bound} or one per joint, got {value}")


def _per_joint(name: str, value: Gain, n: int) -> np.ndarray:
    """``value`` as an array of shape (n,), or a LabError naming the wrong size."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return np.full(n, float(array))
    if array.shape != (n,):
        raise LabError(f"{name} has {array.size} values for {n} joints: give one or {n}")
    return array.copy()


class _TrackingController:
    """What the four laws share: gains per joint, the believed model, the trajectory."""

    #: The names of this law's terms, in the order ``compute`` returns them.
    term_names: tuple[str, ...] = ()

    def __init__(
        self,
        gains: TrackingGains,
        dynamics: RigidBodyDynamics,
        trajectory: Trajectory,
        dt_s: float,
    ) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise LabError(f"dt_s must be > 0 s, got {dt_s}")
        self.dynamics = dynamics
        self.trajectory = trajectory
        self.dt_s = dt_s
        self.n_joints = dynamics.n_joints
        self.gains = gains
        self.signals: tuple[Signal, ...] = (
            Signal("error", "rad", self.n_joints, "Tracking error e = q_d − q of each joint"),
        )

    @property
    def gains(self) -> TrackingGains:
        return self._gains

    @gains.setter
    def gains(self, gains: TrackingGains) -> None:
        """Replace the gains (live: the controllers have no state to carry over)."""
        n = self.n_joints
        self._kp, self._kd = _per_joint("kp", gains.kp, n), _per_joint("kd", gains.kd, n)
        self._gains = gains

    def reset(self) -> None:
        """Nothing to forget: the laws are static."""

    def _command(self, terms: tuple[np.ndarray, ...], signals: dict[str, np.ndarray]) -> Command:
        """τ = the sum of ``terms`` (named by ``term_names``), kept as floats in :class:`Terms`."""
        tau = terms[0] + terms[1]  # a new array: the terms may be the dynamics' own buffers
        floats = [*terms[0].tolist(), *terms[1].tolist()]
        for term in terms[2:]:
            tau += term
            floats += term.tolist()  # ~3× cheaper than np.concatenate(terms).tolist() at n ≤ 7
        return _new_command(Command, (tau, Terms(self.term_names, floats, self.n_joints), signals))


class PdGravity(_TrackingController):
    """τ = Kp e + Kd ė + ĝ(q): PD on the tracking error plus the believed gravity torque.

    With an exact ĝ it regulates to any constant q_d with zero steady-state error, but it does
    not anticipate a moving reference: the error grows with the reference's speed.
    Terms: ``"feedback"`` (Kp e + Kd ė) and ``"gravity"`` (ĝ).
    """

    term_names: tuple[str, ...] = ("feedback", "gravity")

    def compute(self, observation: Observation) -> Command:
        _, q, qd, q_ref, qd_ref, _ = observation
        e = q_ref - q
        self.dynamics.update(q)
        feedback = self._kp * e + self._kd * (qd_ref - qd)
        return self._command((feedback, self.dynamics.gravity_nm), {"error": e})


class PdFeedforward(_TrackingController):
    """τ = Kp e + Kd ė + M̂(q) q̈_d + Ĉ(q, q̇) q̇_d + ĝ(q) (Paden and Panja's PD+).

    Ĉ(q, q̇) q̇_d is computed exactly, with C the Christoffel form (Ṁ − 2C skew-symmetric, the
    property PD+'s stability proof needs), by polarizing MuJoCo's Coriolis torque (see
    :meth:`~lab.dynamics.RigidBodyDynamics.coriolis_nm`) — not the common approximation
    C(q, q̇_d) q̇_d of the bias at (q, q̇_d). Terms: ``"feedback"``, ``"feedforward"``
    (M̂ q̈_d), ``"coriolis"`` (Ĉ q̇_d) and ``"gravity"``.
    """

    term_names: tuple[str, ...] = ("feedback", "feedforward", "coriolis", "gravity")

    def compute(self, observation: Observation) -> Command:
        t_s, q, qd, q_ref, qd_ref, _ = observation
        e = q_ref - q
        dynamics = self.dynamics
        dynamics.update(q, qd)
        feedback = self._kp * e + self._kd * (qd_ref - qd)
        return self._command(
            (
                feedback,
                dynamics.mass_matrix.dot(self.trajectory.acceleration_rad_s2(t_s)),
                dynamics.coriolis_nm(qd_ref),
                dynamics.gravity_nm,
            ),
            {"error": e},
        )


class ComputedTorque(_TrackingController):
    """τ = M̂(q) (q̈_d + Kd ė + Kp e) + Ĉ(q, q̇) q̇ + ĝ(q): feedback linearization.

    With M̂, Ĉ, ĝ exact (and no unmodelled damping) every joint's error obeys
    ë + Kd ė + Kp e = 0, independently of the others. Terms: ``"feedforward"`` (M̂ q̈_d),
    ``"feedback"`` (M̂ (Kd ė + Kp e)), ``"coriolis"`` (Ĉ q̇) and ``"gravity"`` (ĝ).

    Cost on arm7: ~21 µs a call (best of 30 runs, a constant reference), ~3.6× one raw
    ``mj_step`` of arm7 measured in the same run; the dynamics update is ~8 µs of it, the rest is
    numpy on 7-vectors and the terms. ``ndarray.dot`` instead of ``@`` (half the call overhead at
    n ≤ 7, the same BLAS product: bit-identical) and the terms' floats joined as lists instead of
    ``np.concatenate(...).tolist()`` took ~20 % off (arm2, best of 40 interleaved runs on the
    loaded 2-core machine: 17.0 → 13.6 µs, the dynamics update 6.5 → 5.8 µs of it).
    """

    term_names: tuple[str, ...] = ("feedforward", "feedback", "coriolis", "gravity")

    def compute(self, observation: Observation) -> Command:
        t_s, q, qd, q_ref, qd_ref, _ = observation
        e = q_ref - q
        dynamics = self.dynamics
        dynamics.update(q, qd)
        mass = dynamics.mass_matrix
        return self._command(
            (
                mass.dot(self.trajectory.acceleration_rad_s2(t_s)),
                mass.dot(self._kd * (qd_ref - qd) + self._kp * e),
                dynamics.velocity_terms_nm,
                dynamics.gravity_nm,
            ),
            {"error": e},
        )


class RobustComputedTorque(ComputedTorque):
    """Computed torque plus the outer-loop robust term u_r = ρ sat(s/φ), s = ė + Λ e.

    τ = M̂(q) (q̈_d + Kd ė + Kp e + u_r) + Ĉ(q, q̇) q̇ + ĝ(q); see the module docstring for
    the sign. Terms: those of :class:`ComputedTorque` plus ``"robust"`` (M̂ u_r). Signals:
    ``"error"`` and ``"s"``, the sliding variable [rad/s].
    """

    term_names: tuple[str, ...] = ("feedforward", "feedback", "robust", "coriolis", "gravity")

    def __init__(
        self,
        gains: TrackingGains,
        robust: RobustGains,
        dynamics: RigidBodyDynamics,
        trajectory: Trajectory,
        dt_s: float,
    ) -> None:
        super().__init__(gains, dynamics, trajectory, dt_s)
        self.robust = robust
        self.signals = (
            *self.signals,
            Signal("s", "rad/s", self.n_joints, "Sliding variable s = ė + Λe of each joint"),
        )

    @property
    def robust(self) -> RobustGains:
        return self._robust

    @robust.setter
    def robust(self, robust: RobustGains) -> None:
        n = self.n_joints
        self._rho = _per_joint("rho", robust.rho, n)
        self._lam = _per_joint("lam", robust.lam, n)
        self._phi = _per_joint("phi", robust.phi, n)
        self._robust = robust

    def compute(self, observation: Observation) -> Command:
        t_s, q, qd, q_ref, qd_ref, _ = observation
        e, ed = q_ref - q, qd_ref - qd
        dynamics = self.dynamics
        dynamics.update(q, qd)
        mass = dynamics.mass_matrix
        s = ed + self._lam * e
        # sat(s/φ) by two ufuncs: np.clip's Python wrapper costs several times more at n = 7.
        u_r = self._rho * np.minimum(np.maximum(s / self._phi, -1.0), 1.0)
        return self._command(
            (
                mass.dot(self.trajectory.acceleration_rad_s2(t_s)),
                mass.dot(self._kd * ed + self._kp * e),
                mass.dot(u_r),
                dynamics.velocity_terms_nm,
                dynamics.gravity_nm,
            ),
            {"error": e, "s": s},
        )
