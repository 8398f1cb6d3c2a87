"""The tabulated trajectories (lab.trajectories.sampled) against the trajectories themselves.

A headless run reads q_d, q̇_d, q̈_d from a table made once; these tests pin that table to the
plain evaluation, float for float: each trajectory's vectorised ``sample`` equals its own
point-by-point methods, a :class:`SampledTrajectory` answers exactly what its trajectory does on
its grid and off it, and the grid is the simulation's own clock.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lab.controllers import Pid, PidGains
from lab.controllers.gravity import GravityCompensatedPid, GravityModel
from lab.errors import LabError
from lab.sim import Simulation, SimulationConfig, load_model
from lab.trajectories import (
    JointSpline,
    Quintic,
    SampledTrajectory,
    Sines,
    TaskSpaceCircle,
    TaskSpaceLine,
    control_instants_s,
    sample,
)


@pytest.fixture(scope="module")
def arm2() -> mujoco.MjModel:
    return load_model("arm2.xml")


@pytest.fixture(scope="module")
def arm7() -> mujoco.MjModel:
    return load_model("arm7.xml")


def trajectories(
    arm2: mujoco.MjModel, arm7: mujoco.MjModel
) -> dict[str, JointSpline | Quintic | Sines]:
    rng = np.random.default_rng(3)
    return {
        "quintic": Quintic(np.array([0.2, -0.5, 1.0]), np.array([1.4, 0.3, 1.0]), 1.3, 0.25),
        "sines": Sines(
            rng.uniform(-1, 1, 3),
            rng.uniform(0, 0.3, (3, 2)),
            np.array([0.4, 0.65]),
            rng.uniform(-np.pi, np.pi, (3, 2)),
        ),
        "three sines": Sines(np.zeros(2), rng.uniform(0, 0.3, (2, 3)), np.array([0.3, 1.1, 2.7])),
        "spline": JointSpline(
            [0.1, 0.4, 0.45, 1.0],
            rng.normal(size=(4, 2)),
            rng.normal(size=(4, 2)),
            rng.normal(size=(4, 2)),
        ),
        "arm2 circle": TaskSpaceCircle(
            arm2, (0.45, 0.0, 0.9), 0.15, 0.8, (0.3, 1.2), revolutions=2
        ),
        "arm7 circle": TaskSpaceCircle(
            arm7,
            (0.5, 0.05, 0.6),
            0.1,
            1.2,
            arm7.key("home").qpos,
            normal=(0.3, 0.4, 0.866),
            axes=(0, 1, 2),
            revolutions=2,
            start_time_s=0.3,
        ),
        "arm2 line": TaskSpaceLine(arm2, (0.45, 0.0, 0.8), (0.6, 0.0, 0.95), 0.7, (0.3, 1.2)),
    }


def instants() -> np.ndarray:
    """A 1 kHz run's control instants (6 s), instants before and after every trajectory, and
    seeded random ones off the grid."""
    random = np.random.default_rng(0).uniform(-0.5, 7.0, 500)
    return np.concatenate([control_instants_s(0.001, 1, 6001), [-1.0, 0.0, 20.0], random])


def point_by_point(trajectory: object, times_s: np.ndarray) -> tuple[np.ndarray, ...]:
    methods = ("position_rad", "velocity_rad_s", "acceleration_rad_s2")
    return tuple(
        np.array([getattr(trajectory, method)(t) for t in times_s.tolist()]) for method in methods
    )


def test_each_trajectorys_vectorised_sample_is_its_point_by_point_evaluation_float_for_float(
    arm2: mujoco.MjModel, arm7: mujoco.MjModel
) -> None:
    times = instants()
    for name, trajectory in trajectories(arm2, arm7).items():
        for what, vectorised, plain in zip(
            ("q", "q̇", "q̈"),
            trajectory.sample(times),
            point_by_point(trajectory, times),
            strict=True,
        ):
            np.testing.assert_array_equal(vectorised, plain, err_msg=f"{name}: {what}")


def test_a_sampled_trajectory_answers_what_its_trajectory_does_on_its_grid_and_off_it(
    arm2: mujoco.MjModel, arm7: mujoco.MjModel
) -> None:
    times = instants()
    grid = control_instants_s(0.001, 1, 4001)  # a shorter run: the later instants are off it
    for name, trajectory in trajectories(arm2, arm7).items():
        table = SampledTrajectory(trajectory, grid)
        for what, looked_up, plain in zip(
            ("q", "q̇", "q̈"),
            point_by_point(table, times),
            point_by_point(trajectory, times),
            strict=True,
        ):
            np.testing.assert_array_equal(looked_up, plain, err_msg=f"{name}: {what}")


def test_sampling_a_trajectory_without_its_own_sample_method_evaluates_it_point_by_point(
    arm2: mujoco.MjModel, arm7: mujoco.MjModel
) -> None:
    class Plain:  # the quintic's methods alone
        def __init__(self, trajectory: Quintic) -> None:
            self.position_rad = trajectory.position_rad
            self.velocity_rad_s = trajectory.velocity_rad_s
            self.acceleration_rad_s2 = trajectory.acceleration_rad_s2

    quintic = trajectories(arm2, arm7)["quintic"]
    assert isinstance(quintic, Quintic)
    times = instants()
    for plain, own in zip(sample(Plain(quintic), times), quintic.sample(times), strict=True):
        np.testing.assert_array_equal(plain, own)


def test_a_sampled_trajectorys_rows_are_read_only(
    arm2: mujoco.MjModel, arm7: mujoco.MjModel
) -> None:
    table = SampledTrajectory(
        trajectories(arm2, arm7)["arm2 circle"], control_instants_s(0.001, 1, 10)
    )
    with pytest.raises(ValueError):
        table.position_rad(0.003)[0] = 1.0


@pytest.mark.parametrize("control_rate_hz", [1000.0, 500.0])
def test_the_control_instants_are_the_simulations_own_clock_to_the_last_bit(
    arm2: mujoco.MjModel, control_rate_hz: float
) -> None:
    pid = Pid(PidGains(kp=100.0, kd=10.0), 1.0 / control_rate_hz, n_joints=2)
    trajectory = Quintic(np.zeros(2), np.array([0.5, 0.8]), duration_s=2.0)
    config = SimulationConfig(control_rate_hz=control_rate_hz)
    simulation = Simulation(
        arm2, GravityCompensatedPid(pid, GravityModel(arm2)), trajectory, config
    )
    result = simulation.run(5.0)
    substeps = round(1.0 / (control_rate_hz * arm2.opt.timestep))
    instants_s = control_instants_s(float(arm2.opt.timestep), substeps, len(result.trace))
    np.testing.assert_array_equal(result.trace.t_s, instants_s)
    assert np.any(instants_s != np.arange(len(instants_s)) * (substeps * 0.001)), (
        "the accumulated clock is not k·dt: a grid of k·dt would miss the look-ups"
    )


def test_control_instants_with_a_bad_argument_are_refused() -> None:
    with pytest.raises(LabError, match="timestep_s > 0"):
        control_instants_s(0.0, 1, 10)
    assert control_instants_s(0.001, 2, 0).shape == (0,)
