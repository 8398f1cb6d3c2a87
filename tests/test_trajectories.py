"""Trajectories against closed forms, finite differences and MuJoCo's forward kinematics.

Every derivative a trajectory returns is checked against central differences of the quantity
it claims to differentiate; every task-space path against the tool point MuJoCo computes from
the joint angles on a fresh ``MjData`` (set qpos, ``mj_kinematics``, read ``site_xpos``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import mujoco
import numpy as np
import pytest
from scipy.interpolate import BPoly

from lab.controllers import Pid, PidGains
from lab.controllers.gravity import GravityCompensatedPid, GravityModel
from lab.errors import LabError
from lab.sim import Reference, Simulation, load_model
from lab.trajectories import JointSpline, Quintic, Sines, TaskSpaceCircle, TaskSpaceLine

#: Central-difference step [s]: truncation ~ε² q⃛ / 6 and rounding ~1e-16 / ε both stay < 1e-9.
EPSILON_S = 1e-5

# arm2 (assets/arm2.xml): shoulder at (x, z) = (0, 1.2) m, links 0.5 m and 0.4 m, so the tip
# reaches between 0.1 m and 0.9 m from the shoulder. This circle spans 0.39–0.69 m from it.
ARM2_CENTRE_M = (0.45, 0.0, 0.9)
ARM2_RADIUS_M = 0.15
ARM2_GUESS_RAD = (0.3, 1.2)  # elbow bent one way (q2 > 0)
# arm7 (assets/arm7.xml): the home keyframe puts the tool at (0.552, 0, 0.595) m; a circle of
# 0.1 m about a nearby centre in a plane tilted away from every world axis.
ARM7_CENTRE_M = (0.5, 0.05, 0.6)
ARM7_RADIUS_M = 0.1
ARM7_NORMAL = (0.3, 0.4, 0.866)
PERIOD_S = 4.0


def central_difference(function: Callable[[float], np.ndarray], t_s: float) -> np.ndarray:
    return (function(t_s + EPSILON_S) - function(t_s - EPSILON_S)) / (2 * EPSILON_S)


class ForwardKinematics:
    """MuJoCo's forward kinematics of site "ee", on the test's own MjData (not the
    trajectory's): set qpos, ``mj_kinematics``, read ``site_xpos`` (and ``mj_jacSite``)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model, self.data = model, mujoco.MjData(model)
        self.site = model.site("ee").id

    def position_m(self, q_rad: np.ndarray) -> np.ndarray:
        """The site's position, world [m], shape (3,)."""
        self.data.qpos[:] = q_rad
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.site].copy()

    def jacobian(self, q_rad: np.ndarray) -> np.ndarray:
        """The site's translational Jacobian [m/rad], shape (3, n)."""
        self.position_m(q_rad)
        mujoco.mj_comPos(self.model, self.data)
        jacobian = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jacobian, None, self.site)
        return jacobian


@pytest.fixture(scope="module")
def arm2() -> mujoco.MjModel:
    return load_model("arm2.xml")


@pytest.fixture(scope="module")
def arm7() -> mujoco.MjModel:
    return load_model("arm7.xml")


@pytest.fixture(scope="module")
def arm2_circle(arm2: mujoco.MjModel) -> TaskSpaceCircle:
    return TaskSpaceCircle(arm2, ARM2_CENTRE_M, ARM2_RADIUS_M, PERIOD_S, ARM2_GUESS_RAD)


@pytest.fixture(scope="module")
def arm7_circle(arm7: mujoco.MjModel) -> TaskSpaceCircle:
    return TaskSpaceCircle(
        arm7,
        ARM7_CENTRE_M,
        ARM7_RADIUS_M,
        PERIOD_S,
        arm7.key("home").qpos,
        normal=ARM7_NORMAL,
        axes=(0, 1, 2),
    )


def sample_times(trajectory: JointSpline, count: int = 400) -> np.ndarray:
    """Times across the whole trajectory, none on a grid point: midpoints of the grid
    intervals (where interpolation errs most) and seeded random times."""
    grid = trajectory.times_s
    midpoints = (grid[:-1] + grid[1:]) / 2
    random = np.random.default_rng(0).uniform(grid[0], grid[-1], count)
    return np.concatenate([midpoints[:: max(1, len(midpoints) // count)], random])


# -- Quintic -------------------------------------------------------------------------------------

START_RAD = np.array([0.2, -0.5, 1.0])
END_RAD = np.array([1.4, 0.3, 1.0])  # the last joint does not move


def quintic() -> Quintic:
    return Quintic(START_RAD, END_RAD, duration_s=2.0, start_time_s=0.5)


def test_the_quintic_starts_and_ends_at_rest_and_holds_its_ends_outside_its_window() -> None:
    trajectory = quintic()
    for t_s, expected in [(-1.0, START_RAD), (0.5, START_RAD), (2.5, END_RAD), (9.0, END_RAD)]:
        np.testing.assert_allclose(trajectory.position_rad(t_s), expected, atol=1e-15)
        np.testing.assert_array_equal(trajectory.velocity_rad_s(t_s), np.zeros(3))
        np.testing.assert_array_equal(trajectory.acceleration_rad_s2(t_s), np.zeros(3))
    np.testing.assert_allclose(
        trajectory.position_rad(1.5),
        (START_RAD + END_RAD) / 2,
        atol=1e-15,
        err_msg="by symmetry the quintic is half way at half time",
    )


def test_the_quintic_is_continuous_in_position_velocity_and_acceleration_at_its_ends() -> None:
    trajectory = quintic()
    epsilon_s = 1e-9
    for t_s in (0.5, 2.5):
        for method in (
            trajectory.position_rad,
            trajectory.velocity_rad_s,
            trajectory.acceleration_rad_s2,
        ):
            for side_s in (t_s - epsilon_s, t_s + epsilon_s):
                jump = method(side_s) - method(t_s)
                # A jump would be O(1); a continuous q, q̇, q̈ change by O(q⃛ ε) ~ 1e-8 here.
                assert np.max(np.abs(jump)) < 1e-6, (
                    f"{method.__name__} jumps by {jump} between t = {t_s} s and {side_s} s"
                )


def test_the_quintic_velocity_and_acceleration_match_finite_differences() -> None:
    trajectory = quintic()
    for t_s in np.linspace(0.5, 2.5, 41)[1:-1]:
        np.testing.assert_allclose(
            trajectory.velocity_rad_s(t_s),
            central_difference(trajectory.position_rad, t_s),
            atol=1e-8,
            err_msg=f"q̇ should be the derivative of q at t = {t_s} s",
        )
        np.testing.assert_allclose(
            trajectory.acceleration_rad_s2(t_s),
            central_difference(trajectory.velocity_rad_s, t_s),
            atol=1e-8,
            err_msg=f"q̈ should be the derivative of q̇ at t = {t_s} s",
        )


def test_the_quintic_reaches_its_closed_form_peak_velocity_and_acceleration() -> None:
    trajectory = quintic()
    delta, duration = np.abs(END_RAD - START_RAD), 2.0
    np.testing.assert_allclose(trajectory.peak_velocity_rad_s, 15 / 8 * delta / duration)
    np.testing.assert_allclose(
        trajectory.peak_acceleration_rad_s2, 10 / math.sqrt(3) * delta / duration**2
    )
    times = np.linspace(0.0, 3.0, 30001)
    velocity = np.array([trajectory.velocity_rad_s(t) for t in times])
    acceleration = np.array([trajectory.acceleration_rad_s2(t) for t in times])
    np.testing.assert_allclose(np.abs(velocity).max(axis=0), trajectory.peak_velocity_rad_s)
    np.testing.assert_allclose(
        np.abs(acceleration).max(axis=0), trajectory.peak_acceleration_rad_s2, rtol=1e-7
    )
    peak_time_s = 0.5 + duration * (0.5 - math.sqrt(3) / 6)
    np.testing.assert_allclose(
        trajectory.acceleration_rad_s2(peak_time_s),
        trajectory.peak_acceleration_rad_s2 * np.sign(END_RAD - START_RAD),
        err_msg="the acceleration peaks at τ = 1/2 − √3/6",
    )


@pytest.mark.parametrize("duration_s", [0.0, -1.0, math.nan, math.inf])
def test_a_quintic_without_a_positive_finite_duration_is_refused(duration_s: float) -> None:
    with pytest.raises(
        LabError, match=re.escape(f"duration_s must be a finite number > 0, got {duration_s!r}")
    ):
        Quintic(START_RAD, END_RAD, duration_s=duration_s)


def test_a_quintic_between_points_of_different_joint_counts_is_refused() -> None:
    with pytest.raises(LabError, match=re.escape("end_rad must have shape (3,), got (2,)")):
        Quintic(START_RAD, np.array([1.0, 2.0]), duration_s=1.0)
    with pytest.raises(LabError, match=re.escape("start_rad must be finite, got [nan]")):
        Quintic(np.array([math.nan]), np.array([1.0]), duration_s=1.0)


# -- Sines ---------------------------------------------------------------------------------------

CENTRE_RAD = np.array([0.1, -0.2, 0.3])
AMPLITUDES_RAD = np.array([[0.2, 0.05], [0.1, 0.0], [0.3, 0.02]])
FREQUENCIES_HZ = np.array([0.5, 3.0])
PHASES_RAD = np.array([[0.0, 1.0], [math.pi / 2, 0.0], [-0.4, 2.5]])


def sines() -> Sines:
    return Sines(CENTRE_RAD, AMPLITUDES_RAD, FREQUENCIES_HZ, PHASES_RAD)


def test_the_sines_are_the_sum_of_their_terms() -> None:
    trajectory = sines()
    for t_s in (0.0, 0.37, 2.9):
        expected = [
            CENTRE_RAD[j]
            + sum(
                AMPLITUDES_RAD[j, k]
                * math.sin(2 * math.pi * FREQUENCIES_HZ[k] * t_s + PHASES_RAD[j, k])
                for k in range(2)
            )
            for j in range(3)
        ]
        np.testing.assert_allclose(trajectory.position_rad(t_s), expected, atol=1e-15)


def test_the_sines_velocity_and_acceleration_match_finite_differences() -> None:
    trajectory = sines()
    for t_s in np.linspace(0.0, 2.0, 21):
        np.testing.assert_allclose(
            trajectory.velocity_rad_s(t_s),
            central_difference(trajectory.position_rad, t_s),
            atol=1e-8,
            err_msg=f"q̇ should be the derivative of q at t = {t_s} s",
        )
        np.testing.assert_allclose(
            trajectory.acceleration_rad_s2(t_s),
            central_difference(trajectory.velocity_rad_s, t_s),
            atol=1e-7,
            err_msg=f"q̈ should be the derivative of q̇ at t = {t_s} s",
        )


def test_sines_without_phases_start_at_their_centre() -> None:
    trajectory = Sines(CENTRE_RAD, AMPLITUDES_RAD, FREQUENCIES_HZ)
    np.testing.assert_allclose(trajectory.position_rad(0.0), CENTRE_RAD, atol=1e-15)


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"amplitudes_rad": np.ones((3, 3))}, "amplitudes_rad must have shape (3, 2), got (3, 3)"),
        ({"phases_rad": np.zeros((2, 2))}, "phases_rad must have shape (3, 2), got (2, 2)"),
        (
            {"frequencies_hz": np.array([0.5, 0.0])},
            "frequencies_hz must be a (K,) array of values > 0, got [0.5, 0.0]",
        ),
        ({"frequencies_hz": np.array([0.5, -2.0])}, "got [0.5, -2.0]"),
        (
            {"centre_rad": np.array([0.0, math.inf, 0.0])},
            "centre_rad must be finite, got [0.0, inf, 0.0]",
        ),
        ({"centre_rad": np.zeros((3, 1))}, "centre_rad must have shape (n,), got (3, 1)"),
    ],
)
def test_sines_of_the_wrong_shape_or_with_bad_values_are_refused(
    arguments: dict[str, np.ndarray], message: str
) -> None:
    values: dict[str, np.ndarray] = {
        "centre_rad": CENTRE_RAD,
        "amplitudes_rad": AMPLITUDES_RAD,
        "frequencies_hz": FREQUENCIES_HZ,
        "phases_rad": PHASES_RAD,
    }
    with pytest.raises(LabError, match=re.escape(message)):
        Sines(**{**values, **arguments})


# -- JointSpline ---------------------------------------------------------------------------------


def test_the_joint_spline_is_the_quintic_hermite_interpolant_scipy_builds() -> None:
    times = np.array([0.0, 0.3, 0.5, 1.2])  # uneven intervals
    rng = np.random.default_rng(1)
    q, qd, qdd = (rng.normal(size=(4, 2)) for _ in range(3))
    spline = JointSpline(times, q, qd, qdd)
    for j in range(2):
        reference = BPoly.from_derivatives(times, np.stack([q[:, j], qd[:, j], qdd[:, j]], axis=1))
        for t_s in np.linspace(0.0, 1.2, 97):
            for order, method in enumerate(
                (spline.position_rad, spline.velocity_rad_s, spline.acceleration_rad_s2)
            ):
                assert method(t_s)[j] == pytest.approx(reference(t_s, order), abs=1e-9), (
                    f"{method.__name__}, joint {j}, t = {t_s} s"
                )


def test_the_joint_spline_holds_its_end_knots_outside_them() -> None:
    spline = JointSpline([0.0, 1.0], [[0.0], [1.0]], [[0.0], [0.0]], [[0.0], [0.0]])
    np.testing.assert_array_equal(spline.position_rad(-0.5), [0.0])
    np.testing.assert_array_equal(spline.position_rad(1.5), [1.0])
    np.testing.assert_array_equal(spline.velocity_rad_s(1.5), [0.0])


# -- TaskSpaceCircle -----------------------------------------------------------------------------

#: The tool may leave the circle between grid points by the interpolation error (measured
#: ~2e-10 m at the default 100 points per period) plus the IK tolerance (1e-10 m).
ON_PATH_M = 1e-8


def circles() -> list[str]:
    return ["arm2_circle", "arm7_circle"]


def task_rows(circle: TaskSpaceCircle) -> list[int]:
    return [0, 2] if circle.n_joints == 2 else [0, 1, 2]


@pytest.mark.parametrize("name", circles())
def test_the_circle_is_a_circle_of_its_radius_in_its_plane(
    name: str, request: pytest.FixtureRequest
) -> None:
    circle: TaskSpaceCircle = request.getfixturevalue(name)
    for t_s in sample_times(circle, 50):
        offset = circle.task_position_m(t_s) - circle.centre_m
        assert np.linalg.norm(offset) == pytest.approx(circle.radius_m, abs=1e-12)
        assert float(offset @ circle.normal) == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(
            circle.task_velocity_m_s(t_s),
            central_difference(circle.task_position_m, t_s),
            atol=1e-8,
            err_msg=f"ẋ_d should be the derivative of x_d at t = {t_s} s",
        )
        np.testing.assert_allclose(
            circle.task_acceleration_m_s2(t_s),
            central_difference(circle.task_velocity_m_s, t_s),
            atol=1e-8,
            err_msg=f"ẍ_d should be the derivative of ẋ_d at t = {t_s} s",
        )


@pytest.mark.parametrize("name", circles())
def test_the_joint_trajectory_puts_the_tool_on_the_circle_between_grid_points(
    name: str, request: pytest.FixtureRequest, arm2: mujoco.MjModel, arm7: mujoco.MjModel
) -> None:
    circle: TaskSpaceCircle = request.getfixturevalue(name)
    fk = ForwardKinematics(arm2 if circle.n_joints == 2 else arm7)
    rows = task_rows(circle)
    worst_m = 0.0
    for t_s in sample_times(circle):
        tool = fk.position_m(circle.position_rad(t_s))
        worst_m = max(worst_m, float(np.abs(tool - circle.task_position_m(t_s))[rows].max()))
    assert worst_m < ON_PATH_M, f"the tool leaves the circle by {worst_m:.3g} m"


def closed_form_arm2_ik(x_m: float, z_m: float, elbow_sign: float) -> np.ndarray:
    """arm2's two solutions by the law of cosines (links 0.5 m and 0.4 m, shoulder at z =
    1.2 m, from assets/arm2.xml's header); ``elbow_sign`` picks the sign of q2."""
    upper, lower, dx, dz = 0.5, 0.4, x_m, 1.2 - z_m
    q2 = elbow_sign * math.acos((dx * dx + dz * dz - upper**2 - lower**2) / (2 * upper * lower))
    q1 = math.atan2(dx, dz) - math.atan2(lower * math.sin(q2), upper + lower * math.cos(q2))
    return np.array([q1, q2])


@pytest.mark.parametrize("elbow_sign", [1.0, -1.0])
def test_the_planar_arm_stays_on_the_elbow_branch_of_its_guess(
    arm2: mujoco.MjModel, elbow_sign: float
) -> None:
    guess = (0.3, 1.2) if elbow_sign > 0 else (1.5, -1.2)
    circle = TaskSpaceCircle(arm2, ARM2_CENTRE_M, ARM2_RADIUS_M, PERIOD_S, guess)
    for t_s in sample_times(circle, 100):
        x_m, _, z_m = circle.task_position_m(t_s)
        difference = circle.position_rad(t_s) - closed_form_arm2_ik(x_m, z_m, elbow_sign)
        wrapped = (difference + math.pi) % (2 * math.pi) - math.pi  # q1 may wind by 2π
        np.testing.assert_allclose(wrapped, 0.0, atol=1e-8, err_msg=f"t = {t_s} s")


@pytest.mark.parametrize("name", circles())
def test_the_joint_velocity_moves_the_tool_at_the_circles_velocity(
    name: str, request: pytest.FixtureRequest, arm2: mujoco.MjModel, arm7: mujoco.MjModel
) -> None:
    circle: TaskSpaceCircle = request.getfixturevalue(name)
    fk = ForwardKinematics(arm2 if circle.n_joints == 2 else arm7)
    rows = task_rows(circle)
    for t_s in sample_times(circle, 60):
        q, qd = circle.position_rad(t_s), circle.velocity_rad_s(t_s)
        expected = circle.task_velocity_m_s(t_s)[rows]
        np.testing.assert_allclose(
            (fk.jacobian(q) @ qd)[rows], expected, atol=1e-8, err_msg=f"J q̇ at {t_s} s"
        )
        tool_velocity = central_difference(lambda t: fk.position_m(circle.position_rad(t)), t_s)
        np.testing.assert_allclose(
            tool_velocity[rows], expected, atol=1e-6, err_msg=f"d/dt FK(q(t)) at {t_s} s"
        )


@pytest.mark.parametrize("name", circles())
def test_the_joint_trajectory_accelerates_the_tool_as_the_circle_does(
    name: str, request: pytest.FixtureRequest, arm2: mujoco.MjModel, arm7: mujoco.MjModel
) -> None:
    circle: TaskSpaceCircle = request.getfixturevalue(name)
    fk = ForwardKinematics(arm2 if circle.n_joints == 2 else arm7)
    rows, step_s = task_rows(circle), 1e-3
    for t_s in sample_times(circle, 30):
        tool = [fk.position_m(circle.position_rad(t_s + k * step_s)) for k in (-1, 0, 1)]
        tool_acceleration = (tool[0] - 2 * tool[1] + tool[2]) / step_s**2
        np.testing.assert_allclose(
            tool_acceleration[rows],
            circle.task_acceleration_m_s2(t_s)[rows],
            atol=1e-5,
            err_msg=f"d²/dt² FK(q(t)) at {t_s} s",
        )


@pytest.mark.parametrize("name", circles())
def test_the_circles_joint_velocity_and_acceleration_match_finite_differences(
    name: str, request: pytest.FixtureRequest
) -> None:
    circle: TaskSpaceCircle = request.getfixturevalue(name)
    for t_s in sample_times(circle, 60):
        np.testing.assert_allclose(
            circle.velocity_rad_s(t_s),
            central_difference(circle.position_rad, t_s),
            atol=1e-7,
            err_msg=f"q̇ should be the derivative of q at t = {t_s} s",
        )
        np.testing.assert_allclose(
            circle.acceleration_rad_s2(t_s),
            central_difference(circle.velocity_rad_s, t_s),
            atol=1e-6,
            err_msg=f"q̈ should be the derivative of q̇ at t = {t_s} s",
        )


def test_the_redundant_arms_joint_velocity_is_the_minimum_norm_one(
    arm7_circle: TaskSpaceCircle, arm7: mujoco.MjModel
) -> None:
    for t_s in sample_times(arm7_circle, 20)[::-1]:
        jacobian = ForwardKinematics(arm7).jacobian(arm7_circle.position_rad(t_s))
        qd = arm7_circle.velocity_rad_s(t_s)
        # Minimum norm ⇔ q̇ has no component in J's null space: q̇ = J⁺ J q̇.
        np.testing.assert_allclose(np.linalg.pinv(jacobian) @ jacobian @ qd, qd, atol=1e-7)


def test_the_redundant_arms_joint_acceleration_needs_its_null_space_term(
    arm7_circle: TaskSpaceCircle, arm7: mujoco.MjModel
) -> None:
    """q̈ = J⁺(ẍ − J̇q̇) gives the tool the right acceleration but is not d/dt (J⁺ ẋ) on a
    redundant arm: the trajectory's q̈ adds (I − J⁺J) J̇ᵀ (JJᵀ)⁻¹ ẋ, and so differentiates q̇."""
    circle, site = arm7_circle, arm7.site("ee").id
    data = mujoco.MjData(arm7)
    jacobian, jacobian_dot = np.zeros((3, 7)), np.zeros((3, 7))
    textbook_error = 0.0
    for t_s in sample_times(circle, 20):
        data.qpos[:], data.qvel[:] = circle.position_rad(t_s), circle.velocity_rad_s(t_s)
        mujoco.mj_kinematics(arm7, data)
        mujoco.mj_comPos(arm7, data)
        mujoco.mj_comVel(arm7, data)
        mujoco.mj_jacSite(arm7, data, jacobian, None, site)
        mujoco.mj_jacDot(
            arm7, data, jacobian_dot, None, data.site_xpos[site], arm7.site_bodyid[site]
        )
        rhs = circle.task_acceleration_m_s2(t_s) - jacobian_dot @ data.qvel
        textbook = np.linalg.pinv(jacobian) @ rhs
        derivative = central_difference(circle.velocity_rad_s, t_s)
        textbook_error = max(textbook_error, float(np.abs(textbook - derivative).max()))
        np.testing.assert_allclose(
            jacobian @ circle.acceleration_rad_s2(t_s), rhs, atol=1e-6, err_msg="J q̈ = ẍ − J̇q̇"
        )
    assert textbook_error > 1e-3, (
        f"J⁺(ẍ − J̇q̇) should miss d/dt q̇ by its null-space term, but only by {textbook_error:.2g}"
    )


def test_the_smooth_circle_starts_and_stops_at_rest_and_cruises_at_two_pi_r_over_the_period(
    arm2_circle: TaskSpaceCircle,
) -> None:
    circle = arm2_circle
    assert circle.duration_s == pytest.approx(5 * PERIOD_S), "3 revolutions: 2 + 1 + 2 periods"
    start, end = 0.0, circle.duration_s
    for t_s in (start - 1.0, start, end, end + 1.0):
        np.testing.assert_allclose(circle.velocity_rad_s(t_s), 0.0, atol=1e-12)
        np.testing.assert_allclose(circle.acceleration_rad_s2(t_s), 0.0, atol=1e-12)
    np.testing.assert_allclose(circle.position_rad(end), circle.position_rad(start), atol=1e-8)
    np.testing.assert_allclose(circle.task_position_m(start), (0.6, 0.0, 0.9), atol=1e-15)
    for t_s in np.linspace(2 * PERIOD_S, 3 * PERIOD_S, 7):  # the steady revolution
        speed = float(np.linalg.norm(circle.task_velocity_m_s(t_s)))
        assert speed == pytest.approx(2 * math.pi * ARM2_RADIUS_M / PERIOD_S, rel=1e-12)
    quarter = circle.task_position_m(2 * PERIOD_S + PERIOD_S / 4)
    np.testing.assert_allclose(
        quarter,
        (0.45, 0.0, 1.05),
        atol=1e-12,
        err_msg="seen from −y the tool goes counter-clockwise: from +x to +z",
    )


def test_a_circle_started_at_full_speed_moves_at_once(arm2: mujoco.MjModel) -> None:
    circle = TaskSpaceCircle(
        arm2, ARM2_CENTRE_M, ARM2_RADIUS_M, 2.0, ARM2_GUESS_RAD, revolutions=1, smooth=False
    )
    assert circle.duration_s == pytest.approx(2.0)
    speed = float(np.linalg.norm(circle.task_velocity_m_s(0.0)))
    assert speed == pytest.approx(2 * math.pi * ARM2_RADIUS_M / 2.0)


@pytest.mark.parametrize(
    ("centre_m", "radius_m"),
    [((0.8, 0.0, 1.2), 0.3), ((0.0, 0.0, 1.2), 0.05)],  # beyond 0.9 m; inside the 0.1 m hole
)
def test_an_unreachable_circle_is_refused_naming_its_centre_and_radius(
    arm2: mujoco.MjModel, centre_m: tuple[float, float, float], radius_m: float
) -> None:
    expected = f"the circle with centre {list(centre_m)} m and radius {radius_m} m"
    with pytest.raises(LabError, match=re.escape(expected)):
        TaskSpaceCircle(arm2, centre_m, radius_m, PERIOD_S, ARM2_GUESS_RAD)


def test_a_circle_out_of_the_planar_arms_plane_is_refused(arm2: mujoco.MjModel) -> None:
    with pytest.raises(LabError, match=re.escape("leaves the task axes (0, 2)")):
        TaskSpaceCircle(arm2, ARM2_CENTRE_M, 0.1, PERIOD_S, ARM2_GUESS_RAD, normal=(0, 0, 1))


def planar_arm(upper_m: float, lower_m: float, elbow_range: str = "") -> mujoco.MjModel:
    """A two-link arm like arm2 (shoulder at z = 1.2 m, hinges about −y, site "ee" at the tip)
    with the given link lengths and, if given, a limited elbow."""
    limit = f' range="{elbow_range}"' if elbow_range else ""
    return mujoco.MjModel.from_xml_string(f"""
<mujoco>
  <worldbody>
    <body pos="0 0 1.2">
      <joint name="shoulder" axis="0 -1 0"/>
      <inertial pos="0 0 -0.2" mass="2" diaginertia="0.04 0.04 0.002"/>
      <body pos="0 0 -{upper_m}">
        <joint name="elbow" axis="0 -1 0"{limit}/>
        <inertial pos="0 0 -0.2" mass="1.5" diaginertia="0.02 0.02 0.001"/>
        <site name="ee" pos="0 0 -{lower_m}"/>
      </body>
    </body>
  </worldbody>
</mujoco>""")


def test_a_circle_through_a_singular_pose_is_refused_naming_where() -> None:
    # Equal links fold the tip onto the shoulder, where the shoulder joint cannot move it (J
    # has rank 1). This circle passes through the shoulder at θ = π, half a period in.
    model = planar_arm(0.4, 0.4)
    expected = "passes through a singular pose at t = 2 s, x = [0.0, 1.2] m"
    with pytest.raises(LabError, match=re.escape(expected)):
        TaskSpaceCircle(
            model, (0.2, 0.0, 1.2), 0.2, PERIOD_S, (1.2, 1.0), smooth=False, revolutions=1
        )


def test_a_circle_needing_a_joint_beyond_its_range_is_refused_naming_the_joint() -> None:
    model = planar_arm(0.5, 0.4, elbow_range="-1 1")
    # Its inner side passes 0.39 m from the shoulder, where the elbow must bend 2.0 rad.
    with pytest.raises(LabError, match=re.escape("needs joint 'elbow' at")):
        TaskSpaceCircle(model, ARM2_CENTRE_M, ARM2_RADIUS_M, PERIOD_S, (0.6, 0.9))


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"radius_m": 0.0}, "radius_m must be a finite number > 0, got 0.0"),
        ({"period_s": -1.0}, "period_s must be a finite number > 0, got -1.0"),
        ({"normal": (0.0, 0.0, 0.0)}, "normal must be a non-zero vector, got [0.0, 0.0, 0.0]"),
        ({"centre_m": (0.4, 0.9)}, "centre_m must have shape (3,), got (2,)"),
        ({"q_guess_rad": (0.3,)}, "q_guess_rad must have shape (2,), got (1,)"),
        ({"revolutions": 1}, "revolutions must be a whole number >= 2"),
    ],
)
def test_a_circle_with_a_bad_argument_is_refused_naming_it(
    arm2: mujoco.MjModel, arguments: dict[str, object], message: str
) -> None:
    values: dict[str, object] = {
        "centre_m": ARM2_CENTRE_M,
        "radius_m": ARM2_RADIUS_M,
        "period_s": PERIOD_S,
        "q_guess_rad": ARM2_GUESS_RAD,
    }
    with pytest.raises(LabError, match=re.escape(message)):
        TaskSpaceCircle(arm2, **{**values, **arguments})  # type: ignore[arg-type]


# -- TaskSpaceLine -------------------------------------------------------------------------------

LINE_START_M, LINE_END_M = (0.3, 0.0, 0.7), (0.6, 0.0, 1.0)


@pytest.fixture(scope="module")
def arm2_line(arm2: mujoco.MjModel) -> TaskSpaceLine:
    return TaskSpaceLine(arm2, LINE_START_M, LINE_END_M, 1.5, ARM2_GUESS_RAD, start_time_s=0.2)


def test_the_line_puts_the_tool_on_the_segment_rest_to_rest(
    arm2_line: TaskSpaceLine, arm2: mujoco.MjModel
) -> None:
    start, end = np.array(LINE_START_M), np.array(LINE_END_M)
    fk = ForwardKinematics(arm2)
    for t_s in sample_times(arm2_line, 100):
        tool = fk.position_m(arm2_line.position_rad(t_s))
        tau = (t_s - 0.2) / 1.5
        expected = start + (end - start) * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
        np.testing.assert_allclose(tool, expected, atol=ON_PATH_M, err_msg=f"t = {t_s} s")
        np.testing.assert_allclose(
            arm2_line.velocity_rad_s(t_s),
            central_difference(arm2_line.position_rad, t_s),
            atol=1e-7,
            err_msg=f"q̇ should be the derivative of q at t = {t_s} s",
        )
    for t_s in (0.0, 0.2, 1.7, 3.0):
        np.testing.assert_allclose(arm2_line.velocity_rad_s(t_s), 0.0, atol=1e-12)
        np.testing.assert_allclose(arm2_line.acceleration_rad_s2(t_s), 0.0, atol=1e-12)
    np.testing.assert_allclose(fk.position_m(arm2_line.position_rad(5.0)), end, atol=1e-9)


def test_a_line_out_of_reach_is_refused_naming_its_ends(arm2: mujoco.MjModel) -> None:
    with pytest.raises(
        LabError, match=re.escape("the line from [0.3, 0.0, 0.7] m to [1.2, 0.0, 0.7] m")
    ):
        TaskSpaceLine(arm2, LINE_START_M, (1.2, 0.0, 0.7), 1.0, ARM2_GUESS_RAD)


# -- As a simulation's reference -----------------------------------------------------------------


def test_every_trajectory_is_a_reference_with_one_value_per_joint(
    arm2_circle: TaskSpaceCircle, arm7_circle: TaskSpaceCircle, arm2_line: TaskSpaceLine
) -> None:
    # Annotated as Reference, so that mypy checks each satisfies the protocol.
    references: list[tuple[Reference, int]] = [
        (quintic(), 3),
        (sines(), 3),
        (arm2_circle, 2),
        (arm7_circle, 7),
        (arm2_line, 2),
    ]
    for reference, n in references:
        for method in (
            reference.position_rad,
            reference.velocity_rad_s,
            reference.acceleration_rad_s2,
        ):
            for t_s in (-1.0, 0.0, 0.7, 100.0):
                value = method(t_s)
                assert value.shape == (n,) and np.all(np.isfinite(value)), (
                    f"{type(reference).__name__}.{method.__name__}({t_s}) gave {value}"
                )


@pytest.mark.parametrize("name", ["arm2_circle", "arm7_circle", "arm2_line"])
def test_a_task_space_trajectory_drives_a_simulation_which_records_it_as_its_reference(
    name: str, request: pytest.FixtureRequest, arm2: mujoco.MjModel, arm7: mujoco.MjModel
) -> None:
    trajectory: JointSpline = request.getfixturevalue(name)
    model = arm2 if trajectory.n_joints == 2 else arm7
    pid = Pid(PidGains(kp=400.0, kd=40.0), 0.001, n_joints=trajectory.n_joints)
    controller = GravityCompensatedPid(pid, GravityModel(model))
    reference: Reference = trajectory
    simulation = Simulation(
        model, controller, reference, initial_q_rad=trajectory.position_rad(0.0)
    )
    result = simulation.run(0.05)
    assert not result.diverged, f"the run diverged: {result.divergence}"
    expected = np.array([trajectory.position_rad(t) for t in result.trace.t_s])
    np.testing.assert_allclose(result.trace.q_ref, expected, atol=1e-15)
    assert np.abs(result.trace.q - expected).max() < 1e-2, "PD + gravity should stay near it"


def test_a_joint_space_trajectory_drives_a_simulation(arm2: mujoco.MjModel) -> None:
    trajectory = Quintic(np.zeros(2), np.array([0.5, 0.8]), duration_s=0.04)
    pid = Pid(PidGains(kp=400.0, kd=40.0), 0.001, n_joints=2)
    result = Simulation(arm2, GravityCompensatedPid(pid, GravityModel(arm2)), trajectory).run(0.05)
    assert not result.diverged, f"the run diverged: {result.divergence}"
    np.testing.assert_allclose(result.trace.q_ref[-1], [0.5, 0.8], atol=1e-15)
