"""The adaptive_arm lesson on the real simulation: what its narrative, report and challenges say
is what the runs do (convergence under persistent excitation, no convergence without it, the
payload picked up mid-run, the fixed computed-torque controller on the same run)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from lab.cli import main
from lab.controllers.slotine_li import SlotineLi
from lab.dynamics import believed_model, with_payload
from lab.lesson import LessonRun, run_lesson
from lab.regressor import INERTIAL, PARAMETER_NAMES, planar_geometry, true_parameters
from lab.sim.assets import load_model
from lessons import LESSONS
from lessons.adaptive_arm import LESSON, Metrics, Params, payload_marker, sample_scope
from lessons.adaptive_arm.metrics import tracking
from lessons.adaptive_arm.model import initial_estimate, reference, sines
from lessons.adaptive_arm.plant import PickUpSimulation, build_simulation

Run = LessonRun[Params, Metrics]


@pytest.fixture(scope="module")
def default_run() -> Run:
    """The default: Slotine–Li, exciting, 1 kg held from the start, guess 30 % off, 30 s (with
    the comparison, as ``robot-lab run`` does)."""
    return run_lesson(LESSON, Params(compare_on_sim=True))


@pytest.fixture(scope="module")
def not_exciting_run() -> Run:
    return run_lesson(
        LESSON, Params(trajectory="not_exciting", compare_on_sim=True), duration_s=12.0
    )


@pytest.fixture(scope="module")
def pick_up_run() -> Run:
    return run_lesson(LESSON, Params(pick_up_at_s=10.0), duration_s=24.0)


def _window(run: Run, start_s: float, end_s: float) -> np.ndarray:
    t = run.result.trace.t_s
    return np.asarray((t >= start_s) & (t < end_s))


def _payload_from_theta3(theta3: np.ndarray) -> np.ndarray:
    model = load_model("arm2.xml")
    return np.asarray((theta3 - true_parameters(model)[2]) / planar_geometry(model).l2_m)


def test_the_lesson_is_registered_after_computed_torque() -> None:
    names = list(LESSONS)
    assert names.index("adaptive_arm") > names.index("computed_torque_arm7"), "it builds on it"
    assert names.index("adaptive_arm") == names.index("mrac") + 1, "after MRAC on the joint"


def test_on_the_exciting_trajectory_the_error_is_below_a_mrad_and_theta_hat_reaches_mujocos_theta(
    default_run: Run,
) -> None:
    metrics = default_run.metrics
    assert not default_run.diverged
    assert metrics.tracking.max_error_rad < 1e-3, f"2nd half: {metrics.tracking.max_error_rad}"
    truth = true_parameters(with_payload(load_model("arm2.xml"), 1.0))
    for estimate, name, true, inertial in zip(
        metrics.estimates, PARAMETER_NAMES, truth, INERTIAL, strict=True
    ):
        assert estimate.name == name
        assert estimate.true == pytest.approx(true, rel=1e-12), "θ is MuJoCo's loaded model's"
        bound = 5.0 if inertial else 30.0
        assert abs(estimate.error_pct) < bound, f"{name}: {estimate.error_pct:.1f} % off"
    assert metrics.payload_estimate_kg == pytest.approx(1.0, rel=0.02)
    assert metrics.payload_true_kg == 1.0


def test_the_adaptive_error_is_what_the_sampling_leaves_with_the_true_parameters(
    default_run: Run,
) -> None:
    """γ = 0 from θ̂(0) = θ (the true, loaded parameters): the best this sampled law can do."""
    simulation = build_simulation(load_model("arm2.xml"), Params())
    controller = simulation.controller
    assert isinstance(controller, SlotineLi)
    controller.theta0 = true_parameters(with_payload(load_model("arm2.xml"), 1.0))
    controller.gains = dataclasses.replace(controller.gains, gamma=0.0)
    simulation.reset()
    floor = tracking(simulation.run(30.0)).max_error_rad
    adaptive = default_run.metrics.tracking.max_error_rad
    assert adaptive < 1.5 * floor, f"adaptive {adaptive:.3g} rad vs the exact model's {floor:.3g}"


def test_computed_torque_with_the_wrong_model_has_over_a_hundred_times_the_error_on_the_same_run(
    default_run: Run,
) -> None:
    comparison = default_run.metrics.comparison
    adaptive, fixed = comparison["slotine_li"], comparison["computed_torque_wrong_model"]
    assert adaptive == default_run.metrics.tracking, "the run's own row is the run"
    assert fixed.rms_error_rad > 100 * adaptive.rms_error_rad, (
        f"computed torque {fixed.rms_error_rad:.3g} rad vs Slotine–Li {adaptive.rms_error_rad:.3g}"
    )
    assert {c.name: c.passed for c in default_run.challenges} == {
        "payload_learned": True,
        "beats_the_wrong_model": True,
    }


def test_the_comparison_row_is_what_computed_torque_does_when_run_on_its_own(
    not_exciting_run: Run,
) -> None:
    params = dataclasses.replace(not_exciting_run.params, controller="computed_torque_wrong_model")
    alone = run_lesson(LESSON, params, duration_s=12.0)
    row = not_exciting_run.metrics.comparison["computed_torque_wrong_model"]
    assert row == alone.metrics.tracking
    assert alone.metrics.comparison["slotine_li"] == not_exciting_run.metrics.tracking
    assert alone.metrics.estimates == () and not alone.challenges[0].passed


def test_without_excitation_the_error_converges_while_theta1_and_the_damping_stay_away(
    not_exciting_run: Run,
) -> None:
    metrics = not_exciting_run.metrics
    assert metrics.tracking.max_error_rad < 1e-5, f"e → 0: {metrics.tracking.max_error_rad}"
    errors = {estimate.name: estimate.error_pct for estimate in metrics.estimates}
    assert abs(errors["theta1_kg_m2"]) > 50.0, f"θ̂1 should stay away: {errors}"
    assert abs(errors["b1"]) > 50.0 and abs(errors["b2"]) > 50.0, f"and the damping: {errors}"
    assert abs(errors["theta3_kg_m"]) < 2.0 and abs(errors["theta4_kg_m"]) < 2.0, (
        f"holding the arm against gravity still identifies θ3 and θ4: {errors}"
    )


def test_after_a_mid_run_pick_up_the_error_recovers_and_the_payload_estimate_moves_to_the_mass(
    pick_up_run: Run,
) -> None:
    trace = pick_up_run.result.trace
    error = np.abs(trace.q - trace.q_ref).max(axis=1)
    payload = _payload_from_theta3(trace.signals["theta_hat"][:, 2])
    before, jump = _window(pick_up_run, 5, 10), _window(pick_up_run, 10, 11)
    after = _window(pick_up_run, 16, 24)
    assert np.all(np.abs(payload[before]) < 0.1), "empty-handed, the payload estimate is ~0"
    assert error[jump].max() > 5 * error[before].max(), "the error jumps when the mass appears"
    assert error[after].max() < 1.5e-3, f"and recovers: {error[after].max():.3g} rad"
    settled = payload[after]
    assert abs(settled.mean() - 1.0) < 0.1, f"the estimate moves to 1 kg: {settled.mean():.3g}"
    assert np.all(np.abs(settled - 1.0) < 0.3), (
        f"swinging less than 30 % about it while the others re-converge: "
        f"{settled.min():.3g} … {settled.max():.3g} kg"
    )
    history = pick_up_run.metrics.theta_true_history
    assert np.allclose(
        history[_window(pick_up_run, 0, 9.99)], true_parameters(load_model("arm2.xml"))
    )


def test_the_plant_carries_mujocos_merged_payload_from_the_pick_up_on_and_drops_it_live() -> None:
    model = load_model("arm2.xml")
    params = Params(pick_up_at_s=0.05)
    simulation = build_simulation(model, params)
    assert isinstance(simulation, PickUpSimulation)
    link2 = model.body("link2").id
    simulation.run(0.04)
    assert not simulation.carrying and simulation.model.body_mass[link2] == model.body_mass[link2]
    simulation.run(0.02)
    loaded = with_payload(model, params.payload_kg)
    assert simulation.carrying
    assert np.allclose(simulation.model.body_ipos, loaded.body_ipos)
    assert simulation.model.body_mass[link2] == pytest.approx(loaded.body_mass[link2])
    values = sample_scope(simulation)
    assert len(values) == 4 and np.all(np.isfinite(values))
    assert values[3] == pytest.approx(true_parameters(loaded)[2]), "the scope's true θ3"
    (ring,) = payload_marker(simulation)
    tool = simulation.data.site_xpos[model.site("ee").id]
    assert np.allclose(ring.points_m.mean(axis=0), tool, atol=0.01)
    controller = simulation.controller
    assert isinstance(controller, SlotineLi)
    theta_hat = controller.theta_hat
    LESSON.apply_params(simulation, dataclasses.replace(params, payload_held=False, kd=12.0))
    assert simulation.controller is controller, "the estimate carries over a live change"
    assert np.array_equal(controller.theta_hat, theta_hat)
    simulation.run(0.01)
    assert not simulation.carrying and payload_marker(simulation) == ()
    assert simulation.model.body_mass[link2] == pytest.approx(model.body_mass[link2])


def test_the_initial_guess_is_exactly_the_model_computed_torque_believes() -> None:
    params = Params(initial_estimate_error_pct=-20.0)
    believed = believed_model(load_model("arm2.xml"), mass_error_pct=-20.0)
    expected = np.where(INERTIAL, true_parameters(believed), 0.0)
    assert np.allclose(initial_estimate(params), expected, rtol=1e-12)


def test_run_json_has_the_issues_keys_and_a_bad_value_exits_2_in_one_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    command = ["run", "adaptive_arm", "--duration", "0.5", "--json"]
    assert main(command) == 0
    printed = json.loads(capsys.readouterr().out)
    for key in ("rms_error_rad", "max_error_rad", "estimates", "comparison", "challenges"):
        assert key in printed, f"missing {key}"
    assert set(printed["estimates"][0]) == {"name", "estimate", "true", "error_pct"}
    assert set(printed["comparison"]) == {"slotine_li", "computed_torque_wrong_model"}
    assert printed["diverged"] is False
    assert main([*command[:-1], "--set", "kd=-3", "--json"]) == 2
    error = capsys.readouterr().err
    assert len(error.strip().splitlines()) == 1 and "kd" in error and "-3" in error


@pytest.mark.parametrize("kind", ["exciting", "not_exciting"])
def test_the_lessons_trajectory_is_lab_trajectories_sines_evaluated_once_per_time(
    kind: str,
) -> None:
    fast, slow = reference(kind), sines(kind)
    for t in np.linspace(0.0, 40.0, 97):
        assert np.allclose(fast.position_rad(t), slow.position_rad(t), rtol=0, atol=1e-12)
        assert np.allclose(fast.velocity_rad_s(t), slow.velocity_rad_s(t), rtol=0, atol=1e-12)
        assert np.allclose(
            fast.acceleration_rad_s2(t), slow.acceleration_rad_s2(t), rtol=0, atol=1e-12
        )
    assert np.allclose(fast.velocity_rad_s(0.0), 0.0, atol=1e-12), "it starts at rest"
