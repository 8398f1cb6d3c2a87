"""The step reference, as a simulation and the lessons that re-step it see it."""

from __future__ import annotations

import numpy as np

from lab.sim.reference import StepReference, is_step_to


def test_a_step_holds_its_initial_value_then_its_final_one_with_no_velocity_or_acceleration() -> (
    None
):
    step = StepReference(np.array([0.1, 0.2]), np.array([0.5, -0.3]), step_time_s=0.5)
    np.testing.assert_array_equal(step.position_rad(0.499), [0.1, 0.2])
    np.testing.assert_array_equal(step.position_rad(0.5), [0.5, -0.3])
    np.testing.assert_array_equal(step.velocity_rad_s(0.5), [0.0, 0.0])
    np.testing.assert_array_equal(step.acceleration_rad_s2(0.7), [0.0, 0.0])


def test_a_step_is_a_step_to_its_final_value_only() -> None:
    step = StepReference(np.array([0.0]), np.array([0.5]), step_time_s=0.5)
    assert is_step_to(step, np.array([0.5]))
    assert not is_step_to(step, np.array([0.0]))


class _Ramp:
    def position_rad(self, t_s: float) -> np.ndarray:
        return np.array([t_s])

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        return np.array([1.0])

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        return np.array([0.0])


def test_a_trajectory_is_never_a_step_so_a_lesson_restepping_it_starts_a_new_step() -> None:
    assert not is_step_to(_Ramp(), np.array([1.0]))
