"""``lab.controllers.state_feedback``: the designs of ``lab.state_feedback_design`` run on the
real simulation.

The step settles in ≈ 4/(ζ ωn), higher Q/R is faster and costs more torque, the observer tracks
with a noisy encoder, the true-state toggle is exactly full state feedback, LQR holds the 2-link
arm against a push, and none of it imports pyplot or python-control.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import mujoco
import numpy as np
import pytest

from lab.analysis import step_metrics
from lab.controllers import Controller
from lab.controllers.state_feedback import ObserverStateFeedback, StateFeedback
from lab.linearization import LinearModel, linearize
from lab.sim import Push, Simulation, SimulationConfig, StepReference, Trace
from lab.state_feedback_design import (
    DesignError,
    discrete_poles,
    lqr,
    observer_gain,
    overshoot_from_zeta,
    place_poles,
    poles_from_wn_zeta,
    reference_gain,
    settling_time_estimate,
)

H = 0.001  # control period [s]
WN, ZETA = 8.0, 0.7  # the joint's design: ωn [rad/s], ζ
STEP_RAD = 0.05  # a small reference step [rad]
ARM_Q0 = np.array([0.6, 0.8])  # the 2-link operating point [rad]


@pytest.fixture(scope="module")
def upright(joint_model: mujoco.MjModel) -> LinearModel:
    """The joint above the horizontal (q0 = 2.5 rad): open-loop unstable."""
    return linearize(joint_model, 2.5)


@pytest.fixture(scope="module")
def arm(arm_model: mujoco.MjModel) -> LinearModel:
    return linearize(arm_model, ARM_Q0)


def step_run(
    model: mujoco.MjModel,
    controller: Controller,
    q0: float,
    duration_s: float,
    noise_std_rad: float = 0.0,
) -> Trace:
    """Hold q0 for 0.1 s, then step the reference by STEP_RAD; the run's trace."""
    reference = StepReference(np.array([q0]), np.array([q0 + STEP_RAD]), 0.1)
    config = SimulationConfig(noise_std_rad=noise_std_rad)
    result = Simulation(model, controller, reference, config, initial_q_rad=q0).run(duration_s)
    assert not result.diverged, f"the loop diverged: {result.divergence}"
    return result.trace


# -- on the real simulation ------------------------------------------------------------------------


@pytest.mark.parametrize("q0", [0.5, 2.5])
def test_pole_placement_on_the_sim_settles_in_about_4_over_zeta_wn(
    joint_model: mujoco.MjModel, q0: float
) -> None:
    linear = linearize(joint_model, q0)
    K = place_poles(linear.A, linear.B, poles_from_wn_zeta(WN, ZETA)).K
    N = reference_gain(linear.A, linear.B, linear.C, K)
    trace = step_run(joint_model, StateFeedback(K, N, linear.q0, linear.tau0, H), q0, 2.0)
    metrics = step_metrics(trace.t_s, trace.q[:, 0], trace.q_ref[:, 0], step_time_s=0.1)
    expected = settling_time_estimate(WN, ZETA)
    assert abs(metrics.settling_time_s - expected) < 0.2 * expected, (
        f"at q0 = {q0} rad a {STEP_RAD} rad step with ωn = {WN}, ζ = {ZETA} should settle "
        f"within 20 % of 4/(ζ ωn) = {expected:.3f} s, took {metrics.settling_time_s:.3f} s"
    )
    assert metrics.overshoot_pct == pytest.approx(overshoot_from_zeta(ZETA), abs=1.0), (
        f"overshoot {metrics.overshoot_pct:.2f} % should be near {overshoot_from_zeta(ZETA):.2f} %"
    )
    assert abs(metrics.steady_state_error) < 0.01 * STEP_RAD, (
        f"N̄ should leave < 1 % error for a small step, got {metrics.steady_state_error:.2e} rad"
    )


def test_raising_q_over_r_shortens_settling_and_raises_peak_torque(
    joint_model: mujoco.MjModel,
) -> None:
    q0 = 0.5
    linear = linearize(joint_model, q0)
    ratios = (10.0, 100.0, 1000.0, 10000.0)
    settling, peak = [], []
    for ratio in ratios:
        K = lqr(linear.A, linear.B, np.diag([ratio, 0.0]), [[1.0]]).K
        N = reference_gain(linear.A, linear.B, linear.C, K)
        trace = step_run(joint_model, StateFeedback(K, N, linear.q0, linear.tau0, H), q0, 4.0)
        metrics = step_metrics(
            trace.t_s,
            trace.q[:, 0],
            trace.q_ref[:, 0],
            u=trace.tau[:, 0] - linear.tau0[0],
            step_time_s=0.1,
        )
        settling.append(metrics.settling_time_s)
        peak.append(metrics.peak_abs_input)
    table = ", ".join(
        f"Q/R = {r:g}: {t:.3f} s, {u:.2f} N·m"
        for r, t, u in zip(ratios, settling, peak, strict=True)
    )
    assert all(np.diff(settling) < 0), f"settling should shorten as Q/R rises: {table}"
    assert all(np.diff(peak) > 0), f"peak torque (beyond τ0) should rise with Q/R: {table}"


def observer_controller(
    linear: LinearModel, *, use_true_state: bool = False
) -> ObserverStateFeedback:
    K = place_poles(linear.A, linear.B, poles_from_wn_zeta(WN, ZETA)).K
    N = reference_gain(linear.A, linear.B, linear.C, K)
    A_d, _ = linear.discrete_matrices(H)
    z_poles = discrete_poles(poles_from_wn_zeta(5 * WN, ZETA), H)
    L = observer_gain(A_d, linear.C, z_poles, domain="discrete")
    return ObserverStateFeedback(linear, K, L, N, H, use_true_state=use_true_state)


def test_the_observer_loop_tracks_a_step_from_a_noisy_encoder_and_its_estimate_converges(
    joint_model: mujoco.MjModel, upright: LinearModel
) -> None:
    noise_rad, q0 = 0.002, float(upright.q0[0])
    controller = observer_controller(upright)
    reference = StepReference(np.array([q0]), np.array([q0 + STEP_RAD]), 0.5)
    simulation = Simulation(
        joint_model,
        controller,
        reference,
        SimulationConfig(noise_std_rad=noise_rad),
        initial_q_rad=q0 + 0.03,  # the estimate starts at q0: 0.03 rad off
    )
    result = simulation.run(2.5)
    assert not result.diverged, f"the observer loop diverged: {result.divergence}"
    trace, history = result.trace, controller.history()
    # 5 % band: the encoder noise (σ = 4 % of the step) would break a 2 % band.
    metrics = step_metrics(
        trace.t_s, trace.q[:, 0], trace.q_ref[:, 0], step_time_s=0.5, settling_band=0.05
    )
    assert metrics.settling_time_s < 1.5 * settling_time_estimate(WN, ZETA), (
        f"the observer-based loop should settle the step, took {metrics.settling_time_s:.3f} s"
    )
    error = history.x_hat - np.hstack([trace.q, trace.qd])
    late = trace.t_s >= 2.0
    rms_q, rms_qd = np.sqrt((error[late] ** 2).mean(axis=0))
    assert abs(error[0, 0]) > 0.029, "the estimate should have started 0.03 rad off"
    assert rms_q < noise_rad, f"q̂ should converge to within the noise: rms {rms_q:.2e} rad"
    assert rms_qd < 0.05, f"q̂̇ should converge to the true velocity: rms {rms_qd:.3f} rad/s"
    assert np.allclose(controller.estimate, history.x_hat[-1]), "estimate is the latest one"


def test_the_true_state_toggle_gives_exactly_the_state_feedback_loop(
    joint_model: mujoco.MjModel, upright: LinearModel
) -> None:
    toggled = observer_controller(upright, use_true_state=True)
    plain = StateFeedback(toggled.K, toggled.reference_gain, upright.q0, upright.tau0, H)
    q0 = float(upright.q0[0])
    with_toggle = step_run(joint_model, toggled, q0, 1.0, noise_std_rad=0.001)
    with_plain = step_run(joint_model, plain, q0, 1.0, noise_std_rad=0.001)
    assert np.array_equal(with_toggle.tau_command, with_plain.tau_command), (
        "feeding the measured state, the observer controller is plain state feedback"
    )


def test_with_a_perfect_start_the_observer_loop_moves_like_full_state_feedback(
    joint_model: mujoco.MjModel, upright: LinearModel
) -> None:
    """Separation principle on the sim: the estimate never needs to converge, so the observer
    only changes the response by what the linear model gets wrong."""
    q0 = float(upright.q0[0])
    estimated = step_run(joint_model, observer_controller(upright), q0, 1.5)
    measured = step_run(joint_model, observer_controller(upright, use_true_state=True), q0, 1.5)
    difference = np.abs(estimated.q - measured.q).max()
    assert difference < 0.02 * STEP_RAD, (
        f"the responses differ by {difference:.2e} rad, more than 2 % of the step"
    )


def test_lqr_holds_the_2_link_arm_within_0_05_rad_after_a_push(
    arm_model: mujoco.MjModel, arm: LinearModel
) -> None:
    """A 5 N·m, 50 ms push on the shoulder (0.25 N·m·s): both joints stay within 0.05 rad of
    q0, the peak is what the linear model predicts (±10 %), and after 2.8 s the arm is back
    within 2 mrad."""
    bound_rad, push = 0.05, Push(0.2, 5.0, 0.05, joint=0)
    design = lqr(arm.A, arm.B, np.diag([100.0, 100.0, 1.0, 1.0]), np.eye(2))
    N = reference_gain(arm.A, arm.B, arm.C, design.K)
    controller = StateFeedback(design.K, N, arm.q0, arm.tau0, H)
    config = SimulationConfig(disturbances=(push,))
    result = Simulation(
        arm_model, controller, StepReference.constant(ARM_Q0), config, initial_q_rad=ARM_Q0
    ).run(3.0)
    assert not result.diverged, f"the arm diverged: {result.divergence}"
    deviation = np.abs(result.trace.q - ARM_Q0)
    peak = deviation.max(axis=0)
    assert (peak < bound_rad).all(), f"the push moved the joints {peak} rad, beyond {bound_rad}"
    # The push is a generalized force held over each control period, exactly like ctrl.
    A_d, B_d = arm.discrete_matrices(H)
    dx, predicted = np.zeros(4), np.zeros(2)
    for t_s in result.trace.t_s:
        dx = (A_d - B_d @ design.K) @ dx + B_d @ np.array([push.torque_at(t_s), 0.0])
        predicted = np.maximum(predicted, np.abs(dx[:2]))
    assert np.allclose(peak, predicted, rtol=0.1), (
        f"peak deviation {peak} rad should match the linear prediction {predicted} rad"
    )
    assert (deviation[-1] < 0.002).all(), f"3 s after the push: still {deviation[-1]} rad off"


def test_a_gain_of_the_wrong_shape_is_refused_naming_its_shape() -> None:
    with pytest.raises(DesignError, match="K has shape"):
        StateFeedback([[1.0, 2.0, 3.0]], [[1.0]], [0.0], [0.0], H)


# -- purity ----------------------------------------------------------------------------------------

PURE_RUN = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from lab.linearization import linearize
    from lab.plots.pole_map import draw_pole_map
    from lab.plots.render import new_figure, figure_to_rgb
    from lab.sim import Simulation, StepReference, load_model
    from lab.controllers.state_feedback import ObserverStateFeedback, StateFeedback
    from lab.state_feedback_design import (discrete_poles, lqr, observer_gain, place_poles,
                                    poles_from_wn_zeta, reference_gain)

    model = load_model("joint.xml")
    plant = linearize(model, 2.5)
    K = place_poles(plant.A, plant.B, poles_from_wn_zeta(8.0, 0.7)).K
    lqr(plant.A, plant.B, np.eye(2), np.eye(1))
    N = reference_gain(plant.A, plant.B, plant.C, K)
    A_d, _ = plant.discrete_matrices(0.001)
    L = observer_gain(A_d, plant.C, discrete_poles([-40.0, -50.0], 0.001), domain="discrete")
    for controller in (StateFeedback(K, N, plant.q0, plant.tau0, 0.001),
                       ObserverStateFeedback(plant, K, L, N, 0.001)):
        Simulation(model, controller, StepReference.constant(2.5), initial_q_rad=2.5).run(0.05)
    figure = new_figure()
    draw_pole_map(figure, np.linalg.eigvals(plant.A), np.linalg.eigvals(plant.A - plant.B @ K))
    figure_to_rgb(figure)
    print(json.dumps(sorted(m for m in sys.modules if m == "matplotlib.pyplot"
                            or m == "control" or m.startswith("control."))))
    """
)


def test_linearizing_designing_and_controlling_never_import_pyplot_or_python_control() -> None:
    """python-control imports matplotlib.pyplot, so the pure path must not import it."""
    completed = subprocess.run(
        [sys.executable, "-c", PURE_RUN], capture_output=True, text=True, timeout=60
    )
    assert completed.returncode == 0, f"the pure run failed:\n{completed.stderr}"
    loaded = json.loads(completed.stdout.strip().splitlines()[-1])
    assert loaded == [], f"the pure path loaded {loaded[:5]}"
