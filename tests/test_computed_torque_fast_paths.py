"""The computed-torque lesson's fast paths against the plain computations they replace.

A headless run reads its reference from a table made once per trajectory and speed, measures
the desired tool path from a cached forward kinematics of that table, the PD gains from a
cached home inertia, and the comparison's other laws from a cache keyed by what their runs
read. Each is pinned here to the plain evaluation, float for float.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lab.dynamics import RigidBodyDynamics, believed_model
from lab.trajectories import SampledTrajectory
from lessons.computed_torque import ARM2_LESSON, Params, _law_tracking, compare, comparison_params
from lessons.computed_torque.arms import (
    ARM2,
    ARM7,
    TRAJECTORIES,
    Arm,
    arm_model,
    run_duration_for,
    sampled_trajectory,
    tool_position_m,
    trajectory,
)
from lessons.computed_torque.controllers import (
    LessonTrajectory,
    build_simulation,
    home_inertia,
    pd_torque_gains,
)
from lessons.computed_torque.model import CONTROLLERS, desired_tool_m, motion_window, tracking


def point_by_point(reference: object, times_s: np.ndarray) -> tuple[np.ndarray, ...]:
    methods = ("position_rad", "velocity_rad_s", "acceleration_rad_s2")
    return tuple(
        np.array([getattr(reference, method)(t) for t in times_s.tolist()]) for method in methods
    )


@pytest.mark.parametrize("arm", [ARM2, ARM7], ids=lambda arm: arm.name)
@pytest.mark.parametrize("kind", TRAJECTORIES)
def test_the_table_of_a_trajectory_holds_its_own_q_d_qd_d_and_qdd_d_on_the_run_grid(
    arm: Arm, kind: str
) -> None:
    for speed in (0.5, 1.35):
        table = sampled_trajectory(arm, kind, speed, 0.001, 1)
        plain = trajectory(arm, kind, speed, 0.0)
        assert table.trajectory is plain
        assert len(table.times_s) == round(run_duration_for(arm, kind, speed) / 0.001) + 1
        for tabulated, evaluated in zip(
            (table.q_rad, table.qd_rad_s, table.qdd_rad_s2),
            point_by_point(plain, table.times_s),
            strict=True,
        ):
            np.testing.assert_array_equal(tabulated, evaluated)


@pytest.mark.parametrize("arm", ["arm2", "arm7"])
def test_a_headless_run_reads_its_reference_from_the_table_at_every_control_instant(
    arm: str,
) -> None:
    params = dataclasses.replace(Params(), arm=arm)
    simulation = ARM2_LESSON.build_simulation(ARM2_LESSON.load_model(params), params)
    reference = simulation.reference
    assert isinstance(reference, LessonTrajectory)
    table = reference.table
    assert isinstance(table, SampledTrajectory), "the headless run has a table"
    result = simulation.run(1.0)
    times = result.trace.t_s
    count = len(times)
    np.testing.assert_array_equal(times, table.times_s[:count])
    plain = point_by_point(reference.reference, times)
    np.testing.assert_array_equal(result.trace.q_ref, plain[0])
    np.testing.assert_array_equal(result.trace.q_ref, table.q_rad[:count])


def test_the_desired_tool_path_from_the_cache_is_the_forward_kinematics_of_the_runs_q_ref() -> None:
    for arm in ("arm2", "arm7"):
        params = dataclasses.replace(Params(), arm=arm, kp=437.0)
        arm_ = ARM7 if arm == "arm7" else ARM2
        result = ARM2_LESSON.build_simulation(ARM2_LESSON.load_model(params), params).run(
            ARM2_LESSON.duration_for(params)
        )
        trace = result.trace
        window = motion_window(arm_, params, trace)
        expected = tool_position_m(arm_model(arm_.model_file), trace.q_ref[window])
        np.testing.assert_array_equal(desired_tool_m(arm_, params, trace, window), expected)


def test_a_trace_off_the_table_gets_its_desired_tool_path_computed() -> None:
    params = Params()
    result = ARM2_LESSON.build_simulation(ARM2_LESSON.load_model(params), params).run(1.0)
    moved = dataclasses.replace(result.trace, q_ref=result.trace.q_ref + 0.01)
    window = motion_window(ARM2, params, moved)
    expected = tool_position_m(arm_model(ARM2.model_file), moved.q_ref[window])
    np.testing.assert_array_equal(desired_tool_m(ARM2, params, moved, window), expected)


@pytest.mark.parametrize("mass_error_pct", [0.0, 20.0, -35.0])
def test_the_pd_gains_from_the_cached_home_inertia_are_those_of_a_fresh_believed_model(
    mass_error_pct: float,
) -> None:
    params = dataclasses.replace(Params(), arm="arm7", mass_error_pct=mass_error_pct, kp=321.0)
    run = ARM2_LESSON.build_simulation(ARM2_LESSON.load_model(params), params).run(0.3)
    metrics = ARM2_LESSON.measure(params, run)
    fresh = RigidBodyDynamics(believed_model(arm_model(ARM7.model_file), mass_error_pct))
    fresh.update(ARM7.home)
    expected = params.kp * np.diag(fresh.mass_matrix)
    assert metrics.pd_kp_nm_rad == tuple(expected.tolist())
    gains = pd_torque_gains(ARM7, home_inertia(ARM7, fresh), params)
    np.testing.assert_array_equal(gains.kp, expected)


def test_the_comparison_parameters_leave_out_only_what_a_laws_run_does_not_read() -> None:
    base = dataclasses.replace(Params(), compare_on_sim=True, kp=512.0)
    robust_moved = dataclasses.replace(base, rho=77.0, lambda_=12.0, boundary_layer=0.2)
    for law in ("pd_gravity", "pd_feedforward", "computed_torque"):
        assert comparison_params(base, law) == comparison_params(robust_moved, law)
    assert comparison_params(base, "robust") != comparison_params(robust_moved, "robust")
    for law in CONTROLLERS:  # Kp is read by every law; Kd only when not critically damped
        assert comparison_params(base, law) != comparison_params(
            dataclasses.replace(base, kp=513.0), law
        )
        assert comparison_params(base, law) == comparison_params(
            dataclasses.replace(base, kd=10.0, scope_joint="2"), law
        )
        free = dataclasses.replace(base, critically_damped=False)
        assert comparison_params(free, law) != comparison_params(
            dataclasses.replace(free, kd=10.0), law
        )


def test_the_comparison_from_its_cache_equals_fresh_runs_of_every_law() -> None:
    params = dataclasses.replace(
        Params(), compare_on_sim=True, kp=611.0, mass_error_pct=15.0, trajectory="quintic"
    )
    model = arm_model(ARM2.model_file)
    result = build_simulation(ARM2, model, params).run(ARM2_LESSON.duration_for(params))
    compare(ARM2, params, result)  # fills the cache
    moved = dataclasses.replace(params, rho=55.0, controller="robust")
    moved_result = build_simulation(ARM2, model, moved).run(ARM2_LESSON.duration_for(moved))
    hits = _law_tracking.cache_info().hits
    cached = compare(ARM2, moved, moved_result)
    assert _law_tracking.cache_info().hits - hits == 2, "PD + gravity and PD+ did not re-run"
    ran_s = float(moved_result.trace.t_s[-1]) + 0.001
    duration = min(2.0 + 0.01, ran_s)  # the quintic's motion at speed 1 ends at 2 s
    for law in CONTROLLERS:
        varied = dataclasses.replace(moved, controller=law, compare_on_sim=False)
        fresh = tracking(ARM2, varied, build_simulation(ARM2, model, varied).run(duration))
        if law == "robust":
            fresh = tracking(ARM2, moved, moved_result)
        assert cached[law] == fresh, law
