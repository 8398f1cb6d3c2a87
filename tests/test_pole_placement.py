"""The pole-placement lesson's claims, checked on the real simulation of assets/joint.xml.

I q̈ + b q̇ + m g l sin q = τ with I = 0.26 kg·m², b = 0.1 N·m·s/rad, m g l = 4.905 N·m. The
expectations are computed here independently: poles from their closed form, eig(A − B K) from
our own linearisation, settling from 4/(ζ ωn), the linear step from scipy's ``lsim``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import mujoco
import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.signal import lsim

from lab.cli import main
from lab.controllers.base import Observation
from lab.controllers.state_feedback import EstimateHistory, ObserverStateFeedback
from lab.lesson import LessonRun, run_lesson
from lab.linearization import linearize
from lab.parameters import param_specs
from lab.plots.render import figure_to_rgb, new_figure
from lab.sim import load_model
from lab.sim.trace import Trace
from lessons import LESSONS
from lessons.pole_placement import LESSON
from lessons.pole_placement.model import (
    STEP_TIME_S,
    Design,
    Metrics,
    Params,
    controller_of,
    design,
    linear_prediction,
    recorded_estimate,
)

H = 0.001  # control period [s]
INERTIA, MGL = 0.26, 4.905  # the joint about its hinge [kg·m²], m g l [N·m]


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model("joint.xml")


def run(duration_s: float = 3.0, **changes: Any) -> LessonRun[Params, Metrics]:
    """The lesson from its defaults with some parameters changed."""
    return run_lesson(LESSON, dataclasses.replace(Params(), **changes), duration_s=duration_s)


def complex_poles(pairs: Any) -> np.ndarray:
    """[re, im] pairs (as in the JSON) → complex, sorted by real then imaginary part."""
    return sorted_poles(np.array([complex(re, im) for re, im in pairs]))


def sorted_poles(values: Any) -> np.ndarray:
    values = np.asarray(values, dtype=complex)
    return values[np.lexsort((values.imag, values.real))]


def second_order_poles(wn: float, zeta: float) -> np.ndarray:
    """The roots of s² + 2ζωn s + ωn², written out."""
    root = complex(zeta**2 - 1.0) ** 0.5
    return sorted_poles([-zeta * wn + wn * root, -zeta * wn - wn * root])


# -- the design ------------------------------------------------------------------------------------

DESIGNS = [
    dict(wn_rad_s=8.0, zeta=0.7),
    dict(wn_rad_s=5.0, zeta=0.3, q0_rad=2.5),  # above the horizontal: open-loop unstable
    dict(wn_rad_s=12.0, zeta=1.0),  # a double pole: Ackermann
    dict(wn_rad_s=6.0, real_poles=True, real_pole_ratio=3.0),
    dict(wn_rad_s=6.0, real_poles=True, real_pole_ratio=1.0),  # a double real pole
]


def requested_poles(changes: dict[str, Any]) -> np.ndarray:
    params = dataclasses.replace(Params(), **changes)
    if params.real_poles:
        return sorted_poles([-params.wn_rad_s, -params.real_pole_ratio * params.wn_rad_s])
    return second_order_poles(params.wn_rad_s, params.zeta)


@pytest.mark.parametrize("changes", DESIGNS, ids=[str(d) for d in DESIGNS])
def test_the_reported_closed_loop_poles_are_eig_a_minus_bk_and_the_requested_ones(
    model: mujoco.MjModel, changes: dict[str, Any]
) -> None:
    lesson_run = run(duration_s=0.3, **changes)
    summary = json.loads(json.dumps(lesson_run.as_json(), allow_nan=False))
    plant = linearize(model, lesson_run.params.q0_rad)
    K = np.array([summary["K"]])
    computed = sorted_poles(np.linalg.eigvals(plant.A - plant.B @ K))
    reported = complex_poles(summary["closed_loop_poles"])
    wanted = requested_poles(changes)
    # A double pole is an ill-conditioned eigenvalue: eig finds it to ~√ε·|s|.
    tolerance = 1e-6 if len(set(np.round(wanted, 9))) == 2 else 1e-5
    assert np.abs(reported - computed).max() < 1e-6, (
        f"the reported poles {reported} should be eig(A − BK) = {computed} for K = {K}"
    )
    assert np.abs(computed - wanted).max() < tolerance * max(1.0, np.abs(wanted).max()), (
        f"{changes}: eig(A − BK) = {computed} should be the requested poles {wanted}"
    )
    assert complex_poles(summary["open_loop_poles"]) == pytest.approx(
        sorted_poles(np.linalg.eigvals(plant.A)), abs=1e-9
    ), "the open-loop poles are eig(A)"


@pytest.mark.parametrize("speed", [2.0, 3.5, 5.0])
def test_the_observer_poles_are_the_requested_multiple_of_the_controller_poles(
    model: mujoco.MjModel, speed: float
) -> None:
    wn, zeta = 8.0, 0.7
    lesson_run = run(duration_s=0.3, wn_rad_s=wn, zeta=zeta, observer_speed=speed)
    wanted = speed * second_order_poles(wn, zeta)
    reported = complex_poles(lesson_run.metrics.observer_poles)
    assert np.abs(reported - wanted).max() < 1e-6 * np.abs(wanted).max(), (
        f"with observer speed {speed} the observer poles should be {speed} × the controller "
        f"poles, {wanted}; the lesson reports {reported}"
    )
    A_d, _ = linearize(model, lesson_run.params.q0_rad).discrete_matrices(H)
    C = np.array([[1.0, 0.0]])
    L = np.array(lesson_run.metrics.L)[:, None]
    achieved = sorted_poles(np.linalg.eigvals(A_d - L @ C))
    assert np.abs(achieved - sorted_poles(np.exp(wanted * H))).max() < 1e-9, (
        f"the sampled observer's poles eig(Φ − LC) = {achieved} should be exp(s·h) of {wanted}"
    )


# -- the step on the sim ---------------------------------------------------------------------------


@pytest.mark.parametrize(("wn", "zeta"), [(8.0, 0.7), (6.0, 0.5), (12.0, 0.6), (16.0, 0.7)])
def test_a_small_step_settles_within_20_percent_of_4_over_zeta_wn(wn: float, zeta: float) -> None:
    lesson_run = run(wn_rad_s=wn, zeta=zeta, step_rad=0.05)
    expected = 4.0 / (zeta * wn)
    measured = lesson_run.metrics.step.settling_time_s
    assert abs(measured - expected) < 0.2 * expected, (
        f"ωn = {wn} rad/s, ζ = {zeta}: a 0.05 rad step through the observer should settle "
        f"within 20 % of 4/(ζ ωn) = {expected:.3f} s, took {measured:.3f} s"
    )
    assert lesson_run.metrics.predicted_settling_time_s == pytest.approx(expected), (
        "the lesson's predicted settling time is 4/(ζ ωn)"
    )


def test_with_the_observer_on_or_off_the_step_settles_alike_separation_principle() -> None:
    """Feeding back x̂ instead of the measured state keeps eig(A − BK): the same step."""
    estimated, measured = run(use_observer=True), run(use_observer=False)
    assert estimated.metrics.closed_loop_poles == measured.metrics.closed_loop_poles, (
        "switching the observer must not change K"
    )
    on, off = estimated.metrics.step.settling_time_s, measured.metrics.step.settling_time_s
    assert abs(on - off) < 0.05 * off, (
        f"separation principle: the step should settle alike with the observer ({on:.3f} s) "
        f"and with the measured state ({off:.3f} s), within 5 %"
    )
    assert abs(estimated.metrics.step.overshoot_pct - measured.metrics.step.overshoot_pct) < 1.0, (
        f"and overshoot alike: {estimated.metrics.step.overshoot_pct:.2f} % vs "
        f"{measured.metrics.step.overshoot_pct:.2f} %"
    )


def test_a_faster_observer_passes_more_encoder_noise_into_the_torque() -> None:
    speeds = (2.0, 3.5, 5.0)
    noise = [run(observer_speed=s, noise_std_rad=0.005).metrics.torque_noise_rms_nm for s in speeds]
    shown = ", ".join(f"{s:g}×: {n:.4f} N·m" for s, n in zip(speeds, noise, strict=True))
    assert all(np.diff(noise) > 0), (
        f"a faster observer trusts the noisy encoder more: the torque noise should grow: {shown}"
    )


def test_the_measured_state_passes_k_times_the_noise_and_a_slow_observer_filters_it() -> None:
    """Observer off, the torque noise is K₁·σ (q is noisy, the simulated q̇ is not); a 2×
    observer low-passes the encoder, so its torque is quieter than that."""
    sigma, wn, zeta = 0.005, 8.0, 0.7
    # det(sI − A + BK) = s² + (b + K₂)/I s + (m g l cos q0 + K₁)/I = s² + 2ζωn s + ωn²
    k1 = INERTIA * wn**2 - MGL * math.cos(Params().q0_rad)
    measured = run(use_observer=False, noise_std_rad=sigma, wn_rad_s=wn, zeta=zeta)
    observed = run(use_observer=True, observer_speed=2.0, noise_std_rad=sigma)
    expected = abs(k1) * sigma
    through_state = measured.metrics.torque_noise_rms_nm
    assert through_state == pytest.approx(expected, rel=0.1), (
        f"feeding the noisy q through K₁ = {k1:.2f} N·m/rad should give torque noise "
        f"K₁·σ = {expected:.4f} N·m, measured {through_state:.4f} N·m"
    )
    through_observer = observed.metrics.torque_noise_rms_nm
    assert through_observer < 0.7 * through_state, (
        f"a 2× observer filters the encoder: torque noise {through_observer:.4f} N·m should be "
        f"well below the measured state's {through_state:.4f} N·m"
    )


def test_the_estimate_converges_from_a_wrong_start_to_within_the_encoder_noise(
    model: mujoco.MjModel,
) -> None:
    offset, sigma = 0.1, 0.002
    params = dataclasses.replace(Params(), start_offset_rad=offset, noise_std_rad=sigma)
    lesson_run = run_lesson(LESSON, params, duration_s=1.5)
    trace = lesson_run.result.trace
    history = recorded_estimate(trace)
    error = history.x_hat - np.hstack([trace.q, trace.qd])
    assert abs(error[0, 0] + offset) < 1e-12, f"the estimate starts at q0, {offset} rad off"
    late = trace.t_s >= 0.5
    rms_q, rms_qd = np.sqrt(np.mean(error[late] ** 2, axis=0))
    assert rms_q < sigma, f"after 0.5 s q̂ should be within the noise σ = {sigma}: {rms_q:.2e} rad"
    assert rms_qd < 0.05, f"after 0.5 s q̂̇ should track q̇ to < 0.05 rad/s RMS: {rms_qd:.3f}"
    perfect = run(noise_std_rad=sigma).metrics.estimate_rms_error_rad
    assert perfect < 0.5 * sigma, (
        f"started right, q̂ should stay within half the noise σ: RMS {perfect:.2e} rad"
    )


def replay_observer(plan: Design, params: Params, trace: Trace) -> EstimateHistory:
    """The observer's estimates during a run, recomputed: the recorded measurements fed through
    an identical controller (it is deterministic, so it commands the recorded torques again)."""
    controller = controller_of(plan, params, history_length=len(trace))
    no_velocity = np.zeros(1)
    for t, q, qd, q_ref in zip(trace.t_s, trace.q_measured, trace.qd, trace.q_ref, strict=True):
        controller.compute(Observation(float(t), q, qd, q_ref, no_velocity))
    return controller.history()


def test_the_recorded_estimate_is_the_live_controllers_and_what_a_replay_gives(
    model: mujoco.MjModel,
) -> None:
    params = dataclasses.replace(Params(), start_offset_rad=0.05, noise_std_rad=0.003)
    simulation = LESSON.build_simulation(model, params)
    trace = simulation.run(1.0).trace
    controller = simulation.controller
    assert isinstance(controller, ObserverStateFeedback)
    live, recorded = controller.history(), recorded_estimate(trace)
    replayed = replay_observer(design(model, params), params, trace)
    assert np.array_equal(recorded.t_s, trace.t_s) and np.array_equal(live.t_s, trace.t_s)
    assert np.array_equal(live.x_hat, recorded.x_hat), (
        "the lesson's metrics read the estimate the simulation recorded: it must be the live "
        "controller's estimate exactly"
    )
    assert np.array_equal(replayed.x_hat, recorded.x_hat), (
        "feeding the recorded measurements through an identical observer must give the "
        "recorded estimates exactly"
    )


# -- the linear prediction -------------------------------------------------------------------------


def test_the_linear_prediction_is_the_continuous_closed_loop_step(model: mujoco.MjModel) -> None:
    params = dataclasses.replace(Params(), step_rad=0.05)
    plan = design(model, params)
    t_s = np.arange(3000) * H
    prediction = linear_prediction(plan, params, t_s)
    A, B, C = plan.plant.A, plan.plant.B, plan.plant.C
    after = t_s >= STEP_TIME_S
    r = np.full(np.count_nonzero(after), params.step_rad)
    _, y, _ = lsim((A - B @ plan.K, B @ plan.reference_gain, C, 0.0), r, t_s[after] - STEP_TIME_S)
    difference = np.abs(prediction.q[after] - params.q0_rad - y).max()
    assert difference < 0.005 * params.step_rad, (
        f"the lesson's sampled prediction should be the continuous (A − BK, BN̄) step to 0.5 % "
        f"of the step; they differ by {difference:.2e} rad"
    )


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"use_observer": False, "start_offset_rad": 0.1},
        {"real_poles": True, "real_pole_ratio": 6.0, "q0_rad": 2.5},
        {"zeta": 1.0, "wn_rad_s": 25.0, "observer_speed": 5.0, "step_rad": -0.8},
    ],
)
def test_the_linear_prediction_in_floats_is_the_numpy_loop_of_the_sampled_closed_loop(
    model: mujoco.MjModel, changes: dict[str, Any]
) -> None:
    """z⁺ = M z + G r iterated with numpy products, as the prediction was first written: the
    plain-float loop gives its numbers to 1e-12 (OpenBLAS's gemv rounds the last bit apart)."""
    params = dataclasses.replace(Params(), **changes)
    plan = design(model, params)
    t_s = np.arange(3000) * H
    prediction = linear_prediction(plan, params, t_s)
    Phi, Gamma = plan.plant.discrete_matrices(plan.dt_s)
    K, L, C, N = plan.K, plan.L, plan.plant.C, plan.reference_gain
    zero = np.zeros_like(K)
    F = np.hstack([zero, -K]) if params.use_observer else np.hstack([-K, zero])
    M = np.vstack([np.hstack([Phi, np.zeros_like(Phi)]), np.hstack([L @ C, Phi - L @ C])])
    M += np.vstack([Gamma, Gamma]) @ F
    G = np.vstack([Gamma, Gamma]) @ N
    r = np.where(t_s >= STEP_TIME_S, params.step_rad, 0.0)
    z, states = np.array([params.start_offset_rad, 0.0, 0.0, 0.0]), np.empty((len(t_s), 4))
    for k in range(len(t_s)):
        states[k] = z
        z = M @ z + G[:, 0] * r[k]
    tau = float(plan.plant.tau0[0]) + states @ F[0] + N[0, 0] * r
    for name, got, expected in [
        ("q", prediction.q, params.q0_rad + states[:, 0]),
        ("qd", prediction.qd, states[:, 1]),
        ("q_hat", prediction.q_hat, params.q0_rad + states[:, 2]),
        ("qd_hat", prediction.qd_hat, states[:, 3]),
        ("tau", prediction.tau, tau),
    ]:
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12, err_msg=name)


def test_the_sim_follows_the_linear_prediction_for_a_small_step_but_not_a_saturating_one() -> None:
    small, large = run(step_rad=0.05), run(step_rad=0.8)
    small_error = small.metrics.prediction_rms_error_rad / 0.05
    large_error = large.metrics.prediction_rms_error_rad / 0.8
    assert small_error < 0.02, (
        f"for a 0.05 rad step the sim should stay within 2 % (RMS) of the linear prediction: "
        f"{small_error:.2%}"
    )
    limit = Params().torque_limit_nm
    assert large.metrics.predicted_peak_torque_nm > limit, (
        f"the 0.8 rad step should ask for more than the {limit} N·m limit"
    )
    assert large.metrics.step.peak_abs_input == pytest.approx(limit), "and the motor saturates"
    assert large_error > 10 * small_error and large_error > 0.1, (
        f"saturated and far from q0 the sim should depart from the prediction: "
        f"{large_error:.1%} of the step RMS vs {small_error:.2%} for the small step"
    )


def test_after_a_large_step_the_arm_rests_where_gravity_balances_the_linear_law() -> None:
    """At rest τ0 + N̄ δr − K₁ δq = m g l sin(q0 + δq): solved here by root finding, with the
    closed forms τ0 = m g l sin q0, N̄ = I ωn², K₁ = I ωn² − m g l cos q0."""
    q0, step, wn = 1.0, 0.3, 8.0
    scenario = dict(q0_rad=q0, step_rad=step, wn_rad_s=wn, noise_std_rad=0.0, torque_limit_nm=50.0)
    measured = run(use_observer=False, **scenario).metrics.step.steady_state_error
    k1, n_bar, tau0 = INERTIA * wn**2 - MGL * math.cos(q0), INERTIA * wn**2, MGL * math.sin(q0)
    rest = brentq(lambda dq: tau0 + n_bar * step - k1 * dq - MGL * math.sin(q0 + dq), 0.0, 1.0)
    assert measured == pytest.approx(step - rest, rel=0.02), (
        f"the linear law balances sin-gravity {step - rest:.4f} rad short of a {step} rad step "
        f"(negative: beyond it); measured {measured:.4f} rad"
    )
    observed = run(use_observer=True, **scenario).metrics.step.steady_state_error
    assert abs(observed) > 1.2 * abs(measured), (
        f"the observer's tangent model is wrong there too, so its biased estimate should add "
        f"to the error: {observed:.4f} rad vs {measured:.4f} rad with the measured state"
    )


# -- challenges ------------------------------------------------------------------------------------

#: For each challenge, parameters found by a small offline search (ωn × ζ × observer speed × q0).
PASSING: dict[str, dict[str, Any]] = {
    "fast_and_quiet": dict(wn_rad_s=10.0, zeta=0.8, observer_speed=2.0, noise_std_rad=0.005),
    "above_the_horizontal": dict(
        wn_rad_s=7.0, zeta=0.8, q0_rad=2.8, step_rad=0.2, torque_limit_nm=5.0
    ),
    "linear_enough": dict(wn_rad_s=12.0, zeta=0.8, q0_rad=0.0, step_rad=0.5, torque_limit_nm=50.0),
}


def test_every_challenge_has_a_passing_parameter_set_listed_here() -> None:
    names = {challenge.name for challenge in LESSON.challenges}
    assert names == set(PASSING), f"the lesson's challenges {names} should each be tested here"


@pytest.mark.parametrize("name", sorted(PASSING))
def test_a_good_parameter_set_passes_the_challenge(name: str) -> None:
    lesson_run = run(**PASSING[name])
    outcome = {c.name: c.passed for c in lesson_run.challenges}
    assert outcome[name], f"{name} should pass with {PASSING[name]}: metrics {lesson_run.metrics}"


def test_the_default_parameters_fail_every_challenge() -> None:
    outcome = {c.name: c.passed for c in run().challenges}
    assert not any(outcome.values()), f"no challenge should be solved by the defaults: {outcome}"


def test_fast_and_quiet_needs_the_observer_the_measured_state_is_too_noisy() -> None:
    lesson_run = run(**{**PASSING["fast_and_quiet"], "use_observer": False})
    noise = lesson_run.metrics.torque_noise_rms_nm
    assert noise > 0.05, f"K₁ on the raw encoder should be too noisy (> 0.05 N·m): {noise:.4f}"


# -- the live simulation ---------------------------------------------------------------------------


def test_apply_params_changes_gains_observer_and_steps_in_place(model: mujoco.MjModel) -> None:
    params = Params()
    simulation = LESSON.build_simulation(model, params)
    simulation.run(0.5)
    controller = simulation.controller
    assert isinstance(controller, ObserverStateFeedback)
    reference = simulation.reference

    faster = dataclasses.replace(params, wn_rad_s=12.0, use_observer=False, noise_std_rad=0.004)
    LESSON.apply_params(simulation, faster)
    assert simulation.controller is controller, "new poles at the same q0: the same controller"
    assert np.allclose(controller.K, design(model, faster).K), "with the new gains"
    assert controller.use_true_state, "the observer switch feeds the measured state"
    assert simulation.config.noise_std_rad == 0.004, "the noise changes at once"
    assert simulation.reference is reference, "no new step when q0 and the step are unchanged"

    moved = dataclasses.replace(faster, q0_rad=1.5, step_rad=0.2)
    now = simulation.time_s
    LESSON.apply_params(simulation, moved)
    assert simulation.controller is not controller, "a new q0 is a new linearisation"
    assert isinstance(simulation.controller, ObserverStateFeedback)
    assert np.allclose(simulation.controller.q0, [1.5]), "linearised at the new q0"
    step = simulation.reference
    assert step.step_time_s == now and np.allclose(step.initial_rad, reference.final_rad), (
        "a new q0 steps from where the reference was"
    )
    assert np.allclose(step.final_rad, [1.7]), "to the new q0 + step"
    assert np.allclose(simulation.initial_q_rad, [1.5]), "Reset starts at the new q0"
    simulation.run(2.0)
    assert abs(simulation.q_rad[0] - 1.7) < 0.01, f"the arm should follow: q = {simulation.q_rad}"

    new_step = LESSON.new_step
    assert new_step is not None, "the lesson offers a new-step button"
    new_step(simulation, moved)
    assert np.allclose(simulation.reference.final_rad, [1.5]), "new step: back to q0"
    new_step(simulation, moved)
    assert np.allclose(simulation.reference.final_rad, [1.7]), "and again to q0 + step"


# -- every interface -------------------------------------------------------------------------------


def test_robot_lab_run_pole_placement_json_prints_gains_poles_and_metrics(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["run", "pole_placement", "--json", "--duration", "1.5"]) == 0, "should run"
    summary = json.loads(capsys.readouterr().out)
    for key in ("K", "L", "reference_gain", "closed_loop_poles", "observer_poles"):
        assert key in summary, f"the JSON should report {key}: {sorted(summary)}"
    for key in ("settling_time_s", "predicted_settling_time_s", "estimate_rms_error_rad"):
        assert isinstance(summary[key], float), f"{key} should be a number: {summary[key]!r}"
    assert len(summary["K"]) == 2 and len(summary["L"]) == 2, "one gain per state"
    assert all(len(pole) == 2 for pole in summary["closed_loop_poles"]), "poles as [re, im]"
    assert set(summary["challenges"]) == {c.name for c in LESSON.challenges}, "one bool each"
    assert summary["params"]["wn_rad_s"] == Params().wn_rad_s, "the parameters it ran with"


def test_the_lesson_is_registered_and_every_parameter_has_a_unit_and_a_valid_default() -> None:
    assert LESSONS["pole_placement"] is LESSON, "robot-lab should know the lesson"
    for spec in param_specs(Params):
        if spec.kind == "float":
            assert spec.unit, f"{spec.name} should show its unit"
            assert spec.low <= spec.default <= spec.high, f"{spec.name}: default out of range"


@pytest.mark.parametrize("changes", [{}, dict(zeta=1.0, q0_rad=2.8, start_offset_rad=0.1)])
def test_the_lesson_runs_short_stays_finite_and_draws_its_report(changes: dict[str, Any]) -> None:
    lesson_run = run(duration_s=0.5, **changes)
    trace = lesson_run.result.trace
    assert not lesson_run.diverged, f"diverged: {lesson_run.result.divergence}"
    for name in ("q", "qd", "tau"):
        assert np.all(np.isfinite(getattr(trace, name))), f"{name} is not finite"
    json.dumps(lesson_run.as_json(), allow_nan=False)
    figure = new_figure()
    LESSON.draw_report(figure, lesson_run)
    pixels = figure_to_rgb(figure)
    assert np.count_nonzero(np.any(pixels < 200, axis=2)) > 1000, "the report should draw lines"
    assert len(figure.subfigs) == 2, "step response and torque beside poles and the estimate"
