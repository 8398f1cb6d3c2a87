"""Model-reference adaptive control (MRAC) of one joint, with a Lyapunov-based adaptive law.

The plant is a joint ``J q̈ + b q̇ + m g l sin q = τ`` whose J, b and m g l the controller does not
know. The reference model states the closed loop wanted, with the reference r as its input::

    ẋ_m = A_m x_m + B_m r,   x_m = [q_m, q̇_m],   A_m = [[0, 1], [−ω_m², −2 ζ_m ω_m]],
    B_m = [0, ω_m²]ᵀ

The control law is linear in four adjustable gains and a regressor::

    τ = k̂ᵀ φ,   φ = [q, q̇, r, sin q],   k̂ = [k_q, k_q̇, k_r, k_g]

and the gains for which the plant *is* the model (the matching gains) are::

    k_q* = −J ω_m²,   k_q̇* = b − 2 ζ_m ω_m J,   k_r* = J ω_m²,   k_g* = m g l

With e = x − x_m, B₀ = [0, 1]ᵀ and the gain error k̃ = k̂ − k*, the error obeys
``ė = A_m e + (1/J) B₀ φᵀ k̃``. With P the solution of the Lyapunov equation
``A_mᵀ P + P A_m = −Q`` (Q > 0) the adaptive law::

    dk̂/dt = −Γ φ B₀ᵀ P e                 (Γ = γ·I)

makes ``V = eᵀ P e + (1/J) k̃ᵀ Γ⁻¹ k̃`` decrease along every solution: ``V̇ = −eᵀ Q e ≤ 0``. Only
the sign of 1/J is needed by the law, never its value. Two classic fixes for noise-driven drift:
σ-modification adds leakage, ``dk̂/dt = −Γ (φ B₀ᵀ P e + σ k̂)`` (V then only decreases outside a
ball), and projection keeps each gain inside a box that holds k* (V still never increases: the
clipped gain is no further from k* in Γ⁻¹'s metric than the unclipped one).

Discrete time: the controller runs every h. It holds τ over the period, integrates the reference
model exactly for r held over the period (zero-order hold, ``expm``), and takes an Euler step of
the adaptive law. V then decreases by ``h eᵀ Q e`` per period up to terms of order h².
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from lab.controllers.base import Command, Observation, Signal, SignalValue, Terms
from lab.errors import LabError

__all__ = [
    "GAIN_NAMES",
    "JointParameters",
    "Mrac",
    "ReferenceModel",
    "lyapunov_matrix",
    "matching_gains",
]

#: The adaptive gains, in the order of the regressor φ = [q, q̇, r, sin q].
GAIN_NAMES = ("k_q", "k_qd", "k_r", "k_g")
#: Each gain's unit.
GAIN_UNITS = ("N·m/rad", "N·m·s/rad", "N·m/rad", "N·m")
#: The command's terms: k_q q + k_qd q̇, k_r r and k_g sin q [N·m].
TERM_NAMES = ("state", "reference", "gravity")


@dataclass(frozen=True)
class ReferenceModel:
    """The second-order reference model ``q̈_m + 2 ζ_m ω_m q̇_m + ω_m² q_m = ω_m² r``.

    Attributes:
        omega_rad_s: Natural frequency ω_m [rad/s], > 0.
        zeta: Damping ratio ζ_m, > 0.
    """

    omega_rad_s: float
    zeta: float

    def __post_init__(self) -> None:
        for name in ("omega_rad_s", "zeta"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise LabError(f"the reference model's {name} must be > 0, got {value}")

    @property
    def A(self) -> np.ndarray:
        """A_m, shape (2, 2) [1/s², 1/s]."""
        w, z = self.omega_rad_s, self.zeta
        return np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])

    @property
    def B(self) -> np.ndarray:
        """B_m, shape (2,) [1/s²]."""
        return np.array([0.0, self.omega_rad_s**2])

    def discrete(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(A_d (2, 2), B_d (2,)): x_m after one period h with r held, ``exp`` of the augmented
        matrix [[A_m, B_m], [0, 0]]·h."""
        augmented = np.zeros((3, 3))
        augmented[:2, :2], augmented[:2, 2] = self.A, self.B
        exponential = scipy.linalg.expm(augmented * dt_s)
        return exponential[:2, :2], exponential[:2, 2]


@dataclass(frozen=True)
class JointParameters:
    """The joint ``J q̈ + b q̇ + m g l sin q = τ``.

    Attributes:
        inertia_kg_m2: J about the hinge [kg·m²] (armature included).
        damping_nm_s_rad: b [N·m·s/rad].
        gravity_nm: m g l, the largest gravity torque [N·m].
    """

    inertia_kg_m2: float
    damping_nm_s_rad: float
    gravity_nm: float


def matching_gains(plant: JointParameters, model: ReferenceModel) -> np.ndarray:
    """k* = [−J ω_m², b − 2 ζ_m ω_m J, J ω_m², m g l], shape (4,): the gains with which
    ``τ = k*ᵀ [q, q̇, r, sin q]`` makes the plant's closed loop the reference model exactly."""
    w, z, inertia = model.omega_rad_s, model.zeta, plant.inertia_kg_m2
    return np.array(
        [
            -inertia * w * w,
            plant.damping_nm_s_rad - 2.0 * z * w * inertia,
            inertia * w * w,
            plant.gravity_nm,
        ]
    )


def lyapunov_matrix(model: ReferenceModel, Q: np.ndarray | None = None) -> np.ndarray:
    """P > 0 with ``A_mᵀ P + P A_m = −Q`` (scipy's ``solve_continuous_lyapunov``), shape (2, 2).

    Args:
        Q: Positive definite, shape (2, 2); default the identity.
    """
    weight = np.eye(2) if Q is None else np.asarray(Q, dtype=float)
    P = scipy.linalg.solve_continuous_lyapunov(model.A.T, -weight)
    return np.asarray(0.5 * (P + P.T))


class Mrac:
    """The MRAC law of this module's docstring on joint 0, called every ``dt_s``.

    The observation's ``q_ref`` is the reference r (the model's input). Each command carries
    the signals ``q_model`` [rad], ``qd_model`` [rad/s] (x_m) and ``gains`` (k̂, the gains
    used for this command, in :data:`GAIN_NAMES` order), all as of this control instant, before
    the adaptation step; its terms are :data:`TERM_NAMES`.

    Args:
        model: The reference model.
        initial_gains: k̂(0), shape (4,) (e.g. :func:`matching_gains` of a guessed plant).
        gamma: Adaptation gain γ ≥ 0 (Γ = γ·I; 0 freezes the gains).
        dt_s: Control period h [s].
        sigma: σ-modification leakage σ ≥ 0 [1/s] (0 = off).
        bounds: (lower, upper), shape (4,) each, the projection box; None = no projection.
        Q: The Lyapunov equation's Q, shape (2, 2); default the identity.
        initial_state: x_m(0) = [q_m, q̇_m] at reset.
    """

    signals = (
        Signal("q_model", "rad", 1, "the reference model's angle q_m"),
        Signal("qd_model", "rad/s", 1, "the reference model's velocity q̇_m"),
        Signal("gains", "mixed", 4, "the adaptive gains k_q, k_qd, k_r, k_g"),
    )

    def __init__(
        self,
        model: ReferenceModel,
        initial_gains: np.ndarray,
        gamma: float,
        dt_s: float,
        sigma: float = 0.0,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
        Q: np.ndarray | None = None,
        initial_state: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        for name, value in (("gamma", gamma), ("sigma", sigma), ("dt_s", dt_s)):
            if not (math.isfinite(value) and value >= 0):
                raise LabError(f"MRAC {name} must be a finite value >= 0, got {value}")
        self.model = model
        self.dt_s = dt_s
        self.gamma = float(gamma)
        self.sigma = float(sigma)
        self.initial_gains = np.asarray(initial_gains, dtype=float).reshape(4).copy()
        self.bounds = None if bounds is None else _checked_bounds(bounds, self.initial_gains)
        self.P = lyapunov_matrix(model, Q)
        self.initial_state = (float(initial_state[0]), float(initial_state[1]))
        Ad, Bd = model.discrete(dt_s)
        # Plain floats: this runs 1000×/s and numpy's per-call cost would dominate.
        (self._a11, self._a12), (self._a21, self._a22) = Ad.tolist()
        self._b1, self._b2 = Bd.tolist()
        self._p21, self._p22 = float(self.P[1, 0]), float(self.P[1, 1])
        self.reset()

    def reset(self) -> None:
        self.gains = self.initial_gains.tolist()
        self.q_model, self.qd_model = self.initial_state

    def continue_from(self, other: Mrac, keep_gains: bool = True) -> None:
        """Take over ``other``'s model state x_m (and its gains, clipped into this law's box,
        if ``keep_gains``): a live change of γ, σ or the projection keeps what was learned."""
        self.q_model, self.qd_model = other.q_model, other.qd_model
        if keep_gains:
            self.gains = self._projected(list(other.gains))

    def compute(self, observation: Observation) -> Command:
        # Written out gain by gain, in plain floats, with no method call per step: this runs
        # 1000×/s and the generic form (zips, list comprehensions, three helper calls) cost
        # 8.6 µs a call against ~2.5 µs here (tests/test_mrac.py pins the same floats as the
        # law written generically).
        q, qd, r = observation.q.item(0), observation.qd.item(0), observation.q_ref.item(0)
        sin_q = math.sin(q)
        gains = self.gains
        k_q, k_qd, k_r, k_g = gains
        q_model, qd_model = self.q_model, self.qd_model
        # τ's terms: state feedback, reference feed-forward, gravity.
        terms = [k_q * q + k_qd * qd, k_r * r, k_g * sin_q]
        # The gains list is never changed in place (each step makes a new one): the signal may
        # hold it as it is.
        signals: dict[str, SignalValue] = {
            "q_model": q_model,
            "qd_model": qd_model,
            "gains": gains,
        }
        # One Euler step of dk̂/dt = −Γ (φ B₀ᵀ P e + σ k̂), φ = [q, q̇, r, sin q].
        s = self._p21 * (q - q_model) + self._p22 * (qd - qd_model)  # B₀ᵀ P e
        step, sigma = self.gamma * self.dt_s, self.sigma
        adapted = [
            k_q - step * (q * s + sigma * k_q),
            k_qd - step * (qd * s + sigma * k_qd),
            k_r - step * (r * s + sigma * k_r),
            k_g - step * (sin_q * s + sigma * k_g),
        ]
        self.gains = adapted if self.bounds is None else self._projected(adapted)
        # x_m over one period with r held (exact for a piecewise-constant r).
        self.q_model = self._a11 * q_model + self._a12 * qd_model + self._b1 * r
        self.qd_model = self._a21 * q_model + self._a22 * qd_model + self._b2 * r
        return Command(np.array([sum(terms)]), Terms(TERM_NAMES, terms, 1), signals)

    def _projected(self, gains: list[float]) -> list[float]:
        """``gains`` clipped into the projection box (unchanged without projection)."""
        if self.bounds is None:
            return gains
        lower, upper = self.bounds
        return [min(max(k, lo), hi) for k, lo, hi in zip(gains, lower, upper, strict=True)]


def _checked_bounds(
    bounds: tuple[np.ndarray, np.ndarray], initial_gains: np.ndarray
) -> tuple[list[float], list[float]]:
    lower = np.asarray(bounds[0], dtype=float).reshape(4)
    upper = np.asarray(bounds[1], dtype=float).reshape(4)
    if not np.all(lower <= upper):
        raise LabError(f"projection bounds must have lower <= upper, got {lower} and {upper}")
    if not np.all((lower <= initial_gains) & (initial_gains <= upper)):
        raise LabError(f"the initial gains {initial_gains} lie outside the projection box")
    return lower.tolist(), upper.tolist()
