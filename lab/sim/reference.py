"""Joint references: what the controller is asked to track."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


class Reference(Protocol):
    """What a simulation asks of a reference each control period (a step, a trajectory).

    Every method returns an array of shape (n,) for n joints; a caller must not modify it.
    """

    def position_rad(self, t_s: float) -> np.ndarray:
        """q_ref(t) [rad]."""
        ...

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        """q̇_ref(t) [rad/s]."""
        ...

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        """q̈_ref(t) [rad/s²] (a feed-forward controller's q̈_d)."""
        ...


@dataclass(frozen=True)
class StepReference:
    """q_ref(t) = ``initial_rad`` before ``step_time_s``, ``final_rad`` from then on.

    Attributes:
        initial_rad: Reference before the step [rad], shape (n,).
        final_rad: Reference after the step [rad], shape (n,).
        step_time_s: Time of the step [s].
    """

    initial_rad: np.ndarray
    final_rad: np.ndarray
    step_time_s: float = 0.0
    _zero_velocity: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_zero_velocity", np.zeros_like(self.final_rad, dtype=float))

    @classmethod
    def constant(cls, value_rad: np.ndarray | float) -> StepReference:
        """A reference that never moves."""
        value = np.atleast_1d(np.asarray(value_rad, dtype=float))
        return cls(value, value, 0.0)

    def position_rad(self, t_s: float) -> np.ndarray:
        """q_ref(t) [rad]."""
        return self.final_rad if t_s >= self.step_time_s else self.initial_rad

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        """q̇_ref(t) [rad/s]: zero (the impulse at the step is not fed forward)."""
        return self._zero_velocity

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        """q̈_ref(t) [rad/s²]: zero (the step's impulse is not fed forward either)."""
        return self._zero_velocity


def is_step_to(reference: Reference, target_rad: np.ndarray) -> bool:
    """Whether ``reference`` is a step that ends at ``target_rad`` (a trajectory never is: a
    lesson re-stepping its reference from where it is then starts a new step)."""
    return isinstance(reference, StepReference) and bool(
        np.array_equal(reference.final_rad, target_rad)
    )
