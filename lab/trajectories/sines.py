"""A sum of sines per joint: a smooth periodic reference, or an excitation."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lab.errors import LabError
from lab.trajectories.checks import finite_array, joint_vector


@dataclass(frozen=True, eq=False)
class Sines:
    """A sum of K sines per joint about a centre (an excitation, or a smooth periodic target)::

        q_j(t) = c_j + Σ_k a_jk sin(2π f_k t + φ_jk)

    It does not start at rest (q̇(0) = Σ_k 2π f_k a_jk cos φ_jk); a lesson that needs a gentle
    start ramps in from a :class:`Quintic`, or picks φ = ±π/2 for a zero initial velocity.

    Attributes:
        centre_rad: c [rad], shape (n,).
        amplitudes_rad: a [rad], shape (n, K).
        frequencies_hz: f [Hz], shape (K,), each > 0.
        phases_rad: φ [rad], shape (n, K); None means all zero.
    """

    centre_rad: np.ndarray
    amplitudes_rad: np.ndarray
    frequencies_hz: np.ndarray
    phases_rad: np.ndarray | None = None
    _omega: np.ndarray = field(init=False, repr=False)
    _phases: np.ndarray = field(init=False, repr=False)
    _rates: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        centre = joint_vector(self.centre_rad, "centre_rad")
        frequencies = finite_array(np.atleast_1d(self.frequencies_hz), "frequencies_hz")
        if frequencies.ndim != 1 or not np.all(frequencies > 0):
            raise LabError(
                f"frequencies_hz must be a (K,) array of values > 0, got {frequencies.tolist()}"
            )
        shape = (centre.size, frequencies.size)
        amplitudes = finite_array(self.amplitudes_rad, "amplitudes_rad", shape)
        phases = finite_array(
            np.zeros(shape) if self.phases_rad is None else self.phases_rad, "phases_rad", shape
        )
        omega = 2.0 * math.pi * frequencies
        for name, value in (
            ("centre_rad", centre),
            ("amplitudes_rad", amplitudes),
            ("frequencies_hz", frequencies),
            ("phases_rad", phases),
            ("_omega", omega),
            ("_phases", phases),
            ("_rates", (amplitudes * omega, -amplitudes * omega**2)),
        ):
            object.__setattr__(self, name, value)

    def _angles(self, t_s: float) -> np.ndarray:
        return self._omega * t_s + self._phases  # (n, K)

    def position_rad(self, t_s: float) -> np.ndarray:
        """q(t) [rad], shape (n,)."""
        return self.centre_rad + (self.amplitudes_rad * np.sin(self._angles(t_s))).sum(axis=1)

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        """q̇(t) = Σ_k 2π f_k a_jk cos(2π f_k t + φ_jk) [rad/s], shape (n,)."""
        return (self._rates[0] * np.cos(self._angles(t_s))).sum(axis=1)

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        """q̈(t) = −Σ_k (2π f_k)² a_jk sin(2π f_k t + φ_jk) [rad/s²], shape (n,)."""
        return (self._rates[1] * np.sin(self._angles(t_s))).sum(axis=1)

    def sample(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈) at each of ``times_s`` [rad, rad/s, rad/s²], each shape (N, n): the
        methods above with one more (leading) axis, element for element the same operations."""
        t = np.asarray(times_s, dtype=float)
        angles = (self._omega * t[:, None])[:, None, :] + self._phases  # (N, n, K)
        sines, cosines = np.sin(angles), np.cos(angles)
        return (
            self.centre_rad + (self.amplitudes_rad * sines).sum(axis=2),
            (self._rates[0] * cosines).sum(axis=2),
            (self._rates[1] * sines).sum(axis=2),
        )
