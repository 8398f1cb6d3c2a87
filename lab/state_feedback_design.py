"""State-feedback design: pole placement, LQR, Luenberger observer gains and reference gains.

The controllers that run these designs are in :mod:`lab.controllers.state_feedback`.

About an operating point (x0 = [q0, 0], u0 = τ0; see :mod:`lab.linearization`) the arm is
``δẋ = A δx + B δu``, ``δy = C δx``. State feedback with reference scaling,

    δu = −K δx + N̄ δr,       closed loop   δẋ = (A − B K) δx + B N̄ δr,

puts the closed-loop poles at ``eig(A − B K)``; ``N̄ = −(C (A − B K)⁻¹ B)⁻¹`` makes the DC gain
from r to y the identity (zero steady-state error on the linear model). K comes from

* **pole placement** (:func:`place_poles`, :func:`ackermann`): choose the poles, e.g. from a
  desired ωn and ζ (:func:`poles_from_wn_zeta`; settling ≈ 4/(ζ ωn), overshoot
  100·exp(−π ζ/√(1 − ζ²)) %);
* **LQR** (:func:`lqr`): minimise ``∫ δxᵀ Q δx + δuᵀ R δu dt``; ``K = R⁻¹ Bᵀ P`` with P from the
  Riccati equation ``Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0``. Raising Q/R buys speed with torque.
  :func:`dlqr` is the same for a sampled model (the discrete Riccati equation).

When only q is measured, a Luenberger observer ``x̂_{k+1} = Φ x̂_k + Γ u_k + L (y_k − C x̂_k)``
estimates q̇; its error obeys ``e_{k+1} = (Φ − L C) e_k``, so L is pole placement on the dual
pair (Φᵀ, Cᵀ) (:func:`observer_gain`). By the separation principle the loop with the observer
has the controller's poles and the observer's poles, each as designed.

Every design function checks its inputs and raises a :class:`DesignError` naming the problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from lab.errors import LabError

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
#: Where poles live: the s-plane (stable: Re s < 0) or the z-plane (stable: |z| < 1).
Domain = Literal["continuous", "discrete"]


class DesignError(LabError, ValueError):
    """A controller or observer cannot be designed from the given matrices or poles."""


class NotControllableError(DesignError):
    """(A, B) is not controllable: some poles cannot be moved by feedback."""


class NotObservableError(DesignError):
    """(A, C) is not observable: some states leave no trace in the measurement."""


@dataclass(frozen=True)
class PolePlacement:
    """A pole-placement design. n states, m inputs.

    Attributes:
        K: State-feedback gain, shape (m, n); ``δu = −K δx``.
        poles_achieved: ``eig(A − B K)``, shape (n,), sorted by real then imaginary part.
    """

    K: FloatArray
    poles_achieved: ComplexArray


@dataclass(frozen=True)
class LqrDesign:
    """An LQR design, continuous (:func:`lqr`) or discrete (:func:`dlqr`). n states, m inputs.

    Attributes:
        K: Optimal gain, shape (m, n): ``R⁻¹ Bᵀ P`` (continuous) or
            ``(R + Bᵀ P B)⁻¹ Bᵀ P A`` (discrete).
        P: Stabilising solution of the algebraic Riccati equation, shape (n, n).
        closed_loop_poles: ``eig(A − B K)``, shape (n,), sorted (s-plane or z-plane).
    """

    K: FloatArray
    P: FloatArray
    closed_loop_poles: ComplexArray


# -- design ----------------------------------------------------------------------------------------


def place_poles(
    A: ArrayLike, B: ArrayLike, poles: ArrayLike, *, domain: Domain = "continuous"
) -> PolePlacement:
    """K with ``eig(A − B K) = poles``, by the robust Tits–Yang method (as ``control.place``).

    Raises:
        DesignError: shapes do not match, poles are not n stable values in conjugate pairs,
            or a pole is repeated more than rank(B) times (for one input use :func:`ackermann`).
        NotControllableError: (A, B) is not controllable.
    """
    # scipy.signal costs ~1 s to import; only a design needs it.
    from scipy.signal import place_poles as tits_yang

    A_, B_ = _square("A", A), _matrix("B", B)
    _same_rows(A_, "B", B_)
    wanted = _poles(poles, A_.shape[0], domain)
    _check_controllable(A_, B_)
    try:
        K = tits_yang(A_, B_, wanted, method="YT").gain_matrix
    except ValueError as error:
        raise DesignError(
            f"cannot place {wanted.tolist()}: {error} (with one input, ackermann() places "
            "repeated poles)"
        ) from None
    return PolePlacement(K, _sorted(np.linalg.eigvals(A_ - B_ @ K)))


def ackermann(
    A: ArrayLike, B: ArrayLike, poles: ArrayLike, *, domain: Domain = "continuous"
) -> PolePlacement:
    """K with ``eig(A − B K) = poles`` by Ackermann's formula (one input; repeated poles allowed).

    ``K = [0 … 0 1] 𝒞⁻¹ φ(A)``, 𝒞 the controllability matrix, φ the desired characteristic
    polynomial. Numerically fragile beyond a few states: a teaching formula.
    """
    A_, B_ = _square("A", A), _matrix("B", B)
    _same_rows(A_, "B", B_)
    if B_.shape[1] != 1:
        raise DesignError(f"Ackermann's formula needs one input; B has shape {B_.shape}")
    wanted = _poles(poles, A_.shape[0], domain)
    _check_controllable(A_, B_)
    polynomial = np.real(np.poly(wanted))  # φ(s) = s^n + a_1 s^(n−1) + … + a_n
    phi_of_A = np.zeros_like(A_)
    for coefficient in polynomial:  # Horner: φ(A) = (…((A + a_1 I) A + a_2 I) A …) + a_n I
        phi_of_A = phi_of_A @ A_ + coefficient * np.eye(A_.shape[0])
    K = np.asarray(np.linalg.solve(_controllability_matrix(A_, B_), phi_of_A)[-1:, :], float)
    return PolePlacement(K, _sorted(np.linalg.eigvals(A_ - B_ @ K)))


def lqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> LqrDesign:
    """Continuous LQR: K minimising ``∫ δxᵀ Q δx + δuᵀ R δu dt`` (as ``control.lqr``).

    P solves ``Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0`` (``scipy.linalg.solve_continuous_are``) and
    ``K = R⁻¹ Bᵀ P``.

    Raises:
        DesignError: shapes do not match, Q is not symmetric positive semi-definite, R is not
            symmetric positive definite, or no stabilising solution exists.
    """
    A_, B_ = _square("A", A), _matrix("B", B)
    _same_rows(A_, "B", B_)
    Q_, R_ = _weights(Q, R, *B_.shape)
    try:
        P = scipy.linalg.solve_continuous_are(A_, B_, Q_, R_)
    except (ValueError, np.linalg.LinAlgError) as error:
        raise DesignError(
            f"no stabilising LQR solution ({error}); is (A, B) stabilisable and every unstable "
            "mode weighted in Q?"
        ) from None
    K = np.linalg.solve(R_, B_.T @ P)
    return LqrDesign(K, P, _sorted(np.linalg.eigvals(A_ - B_ @ K)))


def dlqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> LqrDesign:
    """Discrete LQR: K minimising ``Σ δx_kᵀ Q δx_k + δu_kᵀ R δu_k`` for
    ``δx_{k+1} = A δx_k + B δu_k`` (as ``control.dlqr``).

    P solves the discrete algebraic Riccati equation
    ``P = Aᵀ P A − Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A + Q`` (``scipy.linalg.solve_discrete_are``),
    ``K = (R + Bᵀ P B)⁻¹ Bᵀ P A``; ``closed_loop_poles`` are the z-plane ``eig(A − B K)``.
    ``δx_0ᵀ P δx_0`` is the optimal cost from ``δx_0``, which makes P the terminal cost that
    lets a finite-horizon MPC act like this infinite-horizon law.

    Raises:
        DesignError: shapes do not match, Q is not symmetric positive semi-definite, R is not
            symmetric positive definite, or no stabilising solution exists.
    """
    A_, B_ = _square("A", A), _matrix("B", B)
    _same_rows(A_, "B", B_)
    Q_, R_ = _weights(Q, R, *B_.shape)
    try:
        P = scipy.linalg.solve_discrete_are(A_, B_, Q_, R_)
    except (ValueError, np.linalg.LinAlgError) as error:
        raise DesignError(
            f"no stabilising discrete LQR solution ({error}); is (A, B) stabilisable and every "
            "unstable mode weighted in Q?"
        ) from None
    K = np.linalg.solve(R_ + B_.T @ P @ B_, B_.T @ P @ A_)
    return LqrDesign(K, P, _sorted(np.linalg.eigvals(A_ - B_ @ K)))


def _weights(Q: ArrayLike, R: ArrayLike, n: int, m: int) -> tuple[FloatArray, FloatArray]:
    """Q (n × n, symmetric positive semi-definite) and R (m × m, positive definite), checked."""
    Q_, R_ = _symmetric("Q", Q, n), _symmetric("R", R, m)
    if np.linalg.eigvalsh(Q_).min() < -1e-12 * max(1.0, float(np.abs(Q_).max())):
        raise DesignError(f"Q must be positive semi-definite; eigenvalues {np.linalg.eigvalsh(Q_)}")
    if np.linalg.eigvalsh(R_).min() <= 0:
        raise DesignError(f"R must be positive definite; eigenvalues {np.linalg.eigvalsh(R_)}")
    return Q_, R_


def observer_gain(
    A: ArrayLike, C: ArrayLike, poles: ArrayLike, *, domain: Domain = "continuous"
) -> FloatArray:
    """Luenberger gain L, shape (n, p), with ``eig(A − L C) = poles``: ``place(Aᵀ, Cᵀ, poles)ᵀ``.

    Raises:
        NotObservableError: (A, C) is not observable.
        DesignError: as :func:`place_poles`, for the dual pair.
    """
    A_, C_ = _square("A", A), _matrix("C", C)
    if C_.shape[1] != A_.shape[0]:
        raise DesignError(f"C has shape {C_.shape}; expected (p, {A_.shape[0]}) for A {A_.shape}")
    try:
        return place_poles(A_.T, C_.T, poles, domain=domain).K.T
    except NotControllableError:
        raise NotObservableError(
            f"(A, C) is not observable: rank of the observability matrix "
            f"{np.linalg.matrix_rank(_controllability_matrix(A_.T, C_.T))} < {A_.shape[0]} states"
        ) from None


def reference_gain(
    A: ArrayLike, B: ArrayLike, C: ArrayLike, K: ArrayLike, *, domain: Domain = "continuous"
) -> FloatArray:
    """N̄, shape (m, p), making the closed loop's DC gain from r to y the identity.

    Continuous ``N̄ = −(C (A − B K)⁻¹ B)⁻¹``; discrete ``N̄ = (C (I − A + B K)⁻¹ B)⁻¹``.

    Raises:
        DesignError: shapes do not match, p ≠ m, A − B K has a pole at the origin (z = 1), or
            the loop has a zero there (y cannot be held at a constant r).
    """
    A_, B_, C_, K_ = _square("A", A), _matrix("B", B), _matrix("C", C), _matrix("K", K)
    n, m = B_.shape[0], B_.shape[1]
    _same_rows(A_, "B", B_)
    if C_.shape[1] != n or K_.shape != (m, n) or C_.shape[0] != m:
        raise DesignError(
            f"shapes do not fit: A {A_.shape}, B {B_.shape}, C {C_.shape}, K {K_.shape}; "
            f"expected C ({m}, {n}) (as many outputs as inputs) and K ({m}, {n})"
        )
    _check_domain(domain)
    closed = A_ - B_ @ K_
    loop = closed if domain == "continuous" else closed - np.eye(n)
    try:
        dc = -C_ @ np.linalg.solve(loop, B_)
        return np.linalg.inv(dc)
    except np.linalg.LinAlgError:
        raise DesignError(
            "the closed loop has a pole or a zero at DC, so no reference gain gives zero "
            "steady-state error"
        ) from None


# -- pole helpers ----------------------------------------------------------------------------------


def poles_from_wn_zeta(
    wn: float, zeta: float, *, n_poles: int = 2, real_pole_factor: float = 5.0
) -> ComplexArray:
    """The roots of ``s² + 2 ζ ωn s + ωn²`` [rad/s], plus ``n_poles − 2`` faster real poles.

    ζ < 1 gives the pair ``−ζ ωn ± j ωn √(1 − ζ²)``; ζ = 1 a double pole at −ωn (one input:
    use :func:`ackermann`); ζ > 1 two real poles ``−ωn (ζ ± √(ζ² − 1))``. The extra poles (for
    models with more than two states) are real and distinct, at
    ``−real_pole_factor · ζ ωn · (1, 1.1, 1.2, …)``, fast enough not to change the response.
    """
    if not (math.isfinite(wn) and wn > 0 and math.isfinite(zeta) and zeta > 0):
        raise DesignError(f"need ωn > 0 rad/s and ζ > 0, got ωn = {wn}, ζ = {zeta}")
    if n_poles < 2 or not real_pole_factor > 0:
        raise DesignError(
            f"need n_poles >= 2 and real_pole_factor > 0, got {n_poles} and {real_pole_factor}"
        )
    root = np.sqrt(complex(zeta**2 - 1.0))
    pair = [-wn * (zeta - root), -wn * (zeta + root)]
    extra = [-real_pole_factor * zeta * wn * (1 + 0.1 * k) for k in range(n_poles - 2)]
    return _sorted(np.array(pair + extra, dtype=complex))


def discrete_poles(poles: ArrayLike, dt_s: float) -> ComplexArray:
    """The z-plane poles ``z = exp(s h)`` that sampling at ``dt_s`` [s] maps s-poles to."""
    return np.exp(np.asarray(poles, dtype=complex) * dt_s)


def settling_time_estimate(wn: float, zeta: float) -> float:
    """2 % settling time [s] of a second-order step, ≈ 4/(ζ ωn) (the envelope e^{−ζ ωn t})."""
    return 4.0 / (zeta * wn)


def overshoot_from_zeta(zeta: float) -> float:
    """Percent overshoot of a second-order step: 100·exp(−π ζ/√(1 − ζ²)), 0 for ζ >= 1."""
    if zeta >= 1:
        return 0.0
    return 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))


# -- controllers -----------------------------------------------------------------------------------


def _matrix(name: str, value: ArrayLike) -> FloatArray:
    array = np.atleast_2d(_floats(name, value))
    if array.ndim != 2 or array.size == 0 or not np.isfinite(array).all():
        raise DesignError(f"{name} must be a finite, non-empty matrix, got {np.asarray(value)!r}")
    return array


def _square(name: str, value: ArrayLike) -> FloatArray:
    array = _matrix(name, value)
    if array.shape[0] != array.shape[1]:
        raise DesignError(f"{name} must be square, got shape {array.shape}")
    return array


def _symmetric(name: str, value: ArrayLike, size: int) -> FloatArray:
    array = _square(name, value)
    if array.shape != (size, size):
        raise DesignError(f"{name} has shape {array.shape}; expected ({size}, {size})")
    if not np.allclose(array, array.T, rtol=1e-10, atol=1e-12):
        raise DesignError(f"{name} must be symmetric, got {array.tolist()}")
    return array


def _same_rows(A: FloatArray, name: str, other: FloatArray) -> None:
    if other.shape[0] != A.shape[0]:
        raise DesignError(
            f"{name} has shape {other.shape}; expected ({A.shape[0]}, m) for A of shape {A.shape}"
        )


def shaped_matrix(name: str, value: ArrayLike, shape: tuple[int, int]) -> FloatArray:
    array = np.atleast_2d(_floats(name, value))
    if array.shape != shape or not np.isfinite(array).all():
        raise DesignError(f"{name} has shape {array.shape}; expected a finite {shape}")
    return array


def _floats(name: str, value: ArrayLike) -> FloatArray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DesignError(f"{name} must be an array of numbers, got {value!r}") from None


def as_vector(name: str, value: ArrayLike) -> FloatArray:
    array = np.atleast_1d(_floats(name, value))
    if array.ndim != 1 or not np.isfinite(array).all():
        raise DesignError(f"{name} must be a finite vector, got {np.asarray(value)!r}")
    return array


def _poles(poles: ArrayLike, n: int, domain: Domain) -> ComplexArray:
    """n finite poles, closed under conjugation, in the stable region of ``domain``."""
    wanted = np.atleast_1d(np.asarray(poles, dtype=complex))
    if wanted.shape != (n,) or not np.isfinite(wanted).all():
        raise DesignError(f"need {n} finite poles, one per state, got {wanted.tolist()}")
    if not np.allclose(_sorted(wanted), _sorted(wanted.conj()), rtol=1e-9, atol=1e-12):
        raise DesignError(f"complex poles must come in conjugate pairs, got {wanted.tolist()}")
    _check_domain(domain)
    unstable = wanted.real >= 0 if domain == "continuous" else np.abs(wanted) >= 1
    if unstable.any():
        region = "the left half-plane (Re s < 0)" if domain == "continuous" else "|z| < 1"
        raise DesignError(f"poles {wanted[unstable].tolist()} are not in {region}")
    return wanted


def _check_domain(domain: str) -> None:
    if domain not in ("continuous", "discrete"):
        raise DesignError(f"domain must be 'continuous' or 'discrete', got {domain!r}")


def _controllability_matrix(A: FloatArray, B: FloatArray) -> FloatArray:
    """``[B, A B, …, A^(n−1) B]``, shape (n, n·m)."""
    blocks = [B]
    for _ in range(A.shape[0] - 1):
        blocks.append(A @ blocks[-1])
    return np.hstack(blocks)


def _check_controllable(A: FloatArray, B: FloatArray) -> None:
    rank = int(np.linalg.matrix_rank(_controllability_matrix(A, B)))
    if rank < A.shape[0]:
        raise NotControllableError(
            f"(A, B) is not controllable: the controllability matrix has rank {rank} < "
            f"{A.shape[0]} states, so not every pole can be moved"
        )


def _sorted(values: ArrayLike) -> ComplexArray:
    array = np.asarray(values, dtype=complex)
    return array[np.lexsort((array.imag, array.real))]
