"""The tracking controllers on the real simulation: computed torque against the closed-form error
dynamics ë + Kd ė + Kp e = 0, PD + gravity's lag, and the robust term under a model error.

"A perfect model" means the believed model is the plant: the plant's joint damping (which
RigidBodyDynamics leaves out) is zeroed in the plant for those tests. Everywhere else the plant
keeps its damping — one more thing the controller does not know."""

from __future__ import annotations

import copy
import math

import control
import mujoco
import numpy as np
import pytest

from lab.analysis.chattering import chattering
from lab.controllers import (
    ComputedTorque,
    Observation,
    PdFeedforward,
    PdGravity,
    RobustComputedTorque,
    RobustGains,
    TrackingGains,
    critically_damped_kd,
    declared_signals,
)
from lab.dynamics import RigidBodyDynamics, believed_model, with_payload
from lab.errors import LabError
from lab.sim import Simulation, StepReference, Trace, load_model
from lab.sim.reference import Reference

H = 0.001  # control period at 1 kHz [s]
KP, KD = 100.0, 20.0  # the computed-torque outer loop: ωn = 10 rad/s, ζ = 1
#: A start configuration of each arm [rad] (arm7: its "home" keyframe).
HOME = {
    "arm2.xml": np.array([0.5, 0.8]),
    "arm7.xml": np.array([0.0, 0.6, 0.0, 1.2, 0.0, 1.3416, 0.7854]),
}


class SineReference:
    """q_d(t) = q0 + A (1 − cos ωt): starts at rest at q0, so only q̈_d is non-zero at t = 0."""

    def __init__(self, q0_rad: np.ndarray, amplitude_rad: np.ndarray | float, omega_rad_s: float):
        self.q0 = np.asarray(q0_rad, dtype=float)
        self.amplitude = np.broadcast_to(np.asarray(amplitude_rad, dtype=float), self.q0.shape)
        self.omega = omega_rad_s

    def position_rad(self, t_s: float) -> np.ndarray:
        return self.q0 + self.amplitude * (1.0 - math.cos(self.omega * t_s))

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        return self.amplitude * self.omega * math.sin(self.omega * t_s)

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        return self.amplitude * self.omega**2 * math.cos(self.omega * t_s)


def undamped(model: mujoco.MjModel) -> mujoco.MjModel:
    """The model without joint damping: then the believed rigid-body model is the plant."""
    plant = copy.deepcopy(model)
    plant.dof_damping[:] = 0.0
    return plant


def run(
    plant: mujoco.MjModel,
    controller: object,
    reference: Reference,
    initial_q_rad: np.ndarray,
    duration_s: float,
) -> Trace:
    simulation = Simulation(plant, controller, reference, initial_q_rad=initial_q_rad)  # type: ignore[arg-type]
    result = simulation.run(duration_s)
    assert not result.diverged, f"the closed loop should stay stable: {result.divergence}"
    return result.trace


def error_of(trace: Trace) -> np.ndarray:
    """e = q_d − q [rad], shape (N, n)."""
    return trace.q_ref - trace.q


def assert_unsaturated(trace: Trace, plant: mujoco.MjModel) -> None:
    limit = np.max(np.abs(plant.actuator_ctrlrange), axis=1)
    peak = np.max(np.abs(trace.tau_command), axis=0)
    assert np.all(peak < limit), f"the motors should not saturate: peak {peak} N·m, limits {limit}"


def second_order_response(t_s: np.ndarray, e0_rad: float) -> np.ndarray:
    """e(t) of ë + Kd ė + Kp e = 0 from (e0, 0), by python-control."""
    system = control.ss([[0.0, 1.0], [-KP, -KD]], [[0.0], [0.0]], [[1.0, 0.0]], [[0.0]])
    response = control.initial_response(system, T=t_s, X0=[e0_rad, 0.0])
    return np.asarray(response.outputs)


def semi_implicit_euler_response(steps: int, e0_rad: float) -> np.ndarray:
    """The same law as MuJoCo integrates it, one step of H per period (implicitfast with no
    damping is semi-implicit Euler): ė ← ė + H (−Kd ė − Kp e), then e ← e + H ė."""
    e, ed, out = e0_rad, 0.0, np.zeros(steps)
    for k in range(steps):
        out[k] = e
        ed += H * (-KD * ed - KP * e)
        e += H * ed
    return out


# -- gains and interface -------------------------------------------------------------------------


def test_critically_damped_kd_is_twice_the_square_root_of_kp() -> None:
    assert critically_damped_kd(100.0) == 20.0
    np.testing.assert_allclose(critically_damped_kd([4.0, 25.0]), [4.0, 10.0])
    zeta = critically_damped_kd(49.0) / (2 * math.sqrt(49.0))
    assert zeta == 1.0, "ë + Kd ė + Kp e has ζ = Kd / (2√Kp)"


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda: TrackingGains(0.0, 1.0),
            r"kp must be a finite value > 0 or one per joint, got 0.0",
        ),
        (
            lambda: TrackingGains(1.0, [1.0, -2.0]),
            r"kd must be a finite value > 0 .*got \[1.0, -2.0\]",
        ),
        (lambda: RobustGains(-1.0, 1.0, 0.1), r"rho must be a finite value >= 0 .*got -1.0"),
        (lambda: RobustGains(1.0, 0.0, 0.1), r"lam must be a finite value > 0 .*got 0.0"),
        (lambda: RobustGains(1.0, 1.0, 0.0), r"phi must be a finite value > 0 .*got 0.0"),
        (lambda: critically_damped_kd(-4.0), r"kp must be > 0, got -4.0"),
    ],
)
def test_gains_are_checked_naming_the_bad_value(make: object, message: str) -> None:
    with pytest.raises(LabError, match=message):
        make()  # type: ignore[operator]


def test_per_joint_gains_must_have_one_value_per_joint() -> None:
    dynamics = RigidBodyDynamics(load_model("arm2.xml"))
    reference = StepReference.constant(HOME["arm2.xml"])
    with pytest.raises(LabError, match="kp has 3 values for 2 joints: give one or 2"):
        ComputedTorque(TrackingGains([1.0, 2.0, 3.0], 1.0), dynamics, reference, H)
    with pytest.raises(LabError, match="dt_s must be > 0 s, got 0.0"):
        PdGravity(TrackingGains(1.0, 1.0), dynamics, reference, 0.0)


def controllers(arm: str, reference: Reference) -> list[object]:
    dynamics = RigidBodyDynamics(load_model(arm))
    kp = np.array([KP, 80.0]) if arm == "arm2.xml" else KP  # per joint, or one for all
    gains = TrackingGains(kp, KD)
    return [
        PdGravity(gains, dynamics, reference, H),
        PdFeedforward(gains, dynamics, reference, H),
        ComputedTorque(gains, dynamics, reference, H),
        RobustComputedTorque(gains, RobustGains(5.0, 10.0, 0.05), dynamics, reference, H),
    ]


@pytest.mark.parametrize("arm", ["arm2.xml", "arm7.xml"])
def test_every_law_returns_terms_that_add_up_to_its_torque_and_its_declared_signals(
    arm: str,
) -> None:
    n = len(HOME[arm])
    reference = SineReference(HOME[arm], 0.3, 2.0)
    t = 0.4
    observation = Observation(
        t,
        HOME[arm] + 0.05,
        np.full(n, -0.3),
        reference.position_rad(t),
        reference.velocity_rad_s(t),
    )
    for controller in controllers(arm, reference):
        command = controller.compute(observation)  # type: ignore[attr-defined]
        name = type(controller).__name__
        total = sum(command.terms.values())
        np.testing.assert_allclose(total, command.tau, rtol=1e-12, atol=1e-12, err_msg=name)
        assert set(command.signals) == {signal.name for signal in declared_signals(controller)}
        np.testing.assert_allclose(command.signals["error"], observation.q_ref - observation.q)
    robust = command.signals["s"]
    e, ed = observation.q_ref - observation.q, observation.qd_ref - observation.qd
    np.testing.assert_allclose(robust, ed + 10.0 * e, err_msg="s = ė + Λe")


@pytest.mark.parametrize("arm", ["arm2.xml", "arm7.xml"])
def test_computed_torque_is_mujocos_inverse_dynamics_of_the_outer_loop_acceleration(
    arm: str,
) -> None:
    # τ = M (q̈_d + Kd ė + Kp e) + C q̇ + g is the rigid-body inverse dynamics of that acceleration:
    # MuJoCo's mj_inverse on the undamped model computes it independently.
    model = load_model(arm)
    reference = SineReference(HOME[arm], 0.3, 2.0)
    rng = np.random.default_rng(0)
    t, n = 0.7, model.nv
    q, qd = HOME[arm] + rng.uniform(-0.2, 0.2, n), rng.uniform(-1, 1, n)
    q_d, qd_d, qdd_d = (
        reference.position_rad(t),
        reference.velocity_rad_s(t),
        reference.acceleration_rad_s2(t),
    )
    controller = ComputedTorque(TrackingGains(KP, KD), RigidBodyDynamics(model), reference, H)
    tau = controller.compute(Observation(t, q, qd, q_d, qd_d)).tau
    data = mujoco.MjData(undamped(model))
    data.qpos[:], data.qvel[:] = q, qd
    data.qacc[:] = qdd_d + KD * (qd_d - qd) + KP * (q_d - q)
    mujoco.mj_inverse(undamped(model), data)
    np.testing.assert_allclose(tau, data.qfrc_inverse, rtol=1e-9, atol=1e-9)
    # PD+ on the reference (q̇ = q̇_d) feeds forward exactly the inverse dynamics of q̈_d.
    pd_plus = PdFeedforward(TrackingGains(KP, KD), RigidBodyDynamics(model), reference, H)
    command = pd_plus.compute(Observation(t, q, qd_d, q_d, qd_d))
    data.qvel[:], data.qacc[:] = qd_d, qdd_d
    mujoco.mj_inverse(undamped(model), data)
    np.testing.assert_allclose(
        command.tau, data.qfrc_inverse + KP * (q_d - q), rtol=1e-9, atol=1e-9
    )


# -- computed torque with a perfect model --------------------------------------------------------

#: Largest departure from the continuous-time e(t), as a fraction of the initial error: the
#: plant is sampled every H = 1 ms (measured 0.31 % for a constant, 0.35 % for a moving reference).
CONTINUOUS_TOLERANCE = 0.01
#: Against the sampled law as MuJoCo integrates it (constant reference): rounding only [rad].
DISCRETE_TOLERANCE_RAD = 1e-12


@pytest.mark.parametrize("arm", ["arm2.xml", "arm7.xml"])
@pytest.mark.parametrize("moving", [False, True], ids=["constant", "sine"])
def test_with_a_perfect_model_each_error_follows_the_second_order_error_dynamics(
    arm: str, moving: bool
) -> None:
    plant = undamped(load_model(arm))
    home, e0 = HOME[arm], 0.1
    reference: Reference = SineReference(home, 0.2, 2.0) if moving else StepReference.constant(home)
    controller = ComputedTorque(TrackingGains(KP, KD), RigidBodyDynamics(plant), reference, H)
    trace = run(plant, controller, reference, home - e0, 1.5)
    assert_unsaturated(trace, plant)
    measured = error_of(trace)
    expected = second_order_response(trace.t_s, e0)
    departure = np.max(np.abs(measured - expected[:, None])) / e0
    assert departure < CONTINUOUS_TOLERANCE, (
        f"every joint's error should follow ë + Kd ė + Kp e = 0 from {e0} rad: it departs from "
        f"the closed form by {departure:.2%} of e0 (allowed {CONTINUOUS_TOLERANCE:.0%})"
    )
    if not moving:
        sampled = semi_implicit_euler_response(len(trace.t_s), e0)
        gap = float(np.max(np.abs(measured - sampled[:, None])))
        assert gap < DISCRETE_TOLERANCE_RAD, (
            f"sampled exactly as MuJoCo integrates, the error dynamics should agree to rounding: "
            f"off by {gap:.3g} rad"
        )


#: How far a joint started on its reference may move while another joint corrects 0.2 rad [rad].
DECOUPLED_RAD = 1e-12


@pytest.mark.parametrize("arm", ["arm2.xml", "arm7.xml"])
def test_computed_torque_decouples_the_joints_where_pd_gravity_does_not(arm: str) -> None:
    plant = undamped(load_model(arm))
    home = HOME[arm]
    reference = StepReference.constant(home)
    start = home.copy()
    start[0] -= 0.2  # only the first joint starts off its reference
    dynamics = RigidBodyDynamics(plant)
    decoupled = run(
        plant, ComputedTorque(TrackingGains(KP, KD), dynamics, reference, H), reference, start, 1.0
    )
    coupled = run(
        plant, PdGravity(TrackingGains(200.0, 40.0), dynamics, reference, H), reference, start, 1.0
    )
    others = np.max(np.abs(error_of(decoupled)[:, 1:]))
    pd_others = np.max(np.abs(error_of(coupled)[:, 1:]))
    assert others < DECOUPLED_RAD, f"computed torque moved the other joints by {others:.3g} rad"
    assert pd_others > 1e-3, (
        f"PD + gravity should couple the joints (the arm's inertia is not diagonal), but the others "
        f"moved only {pd_others:.3g} rad"
    )


# -- PD + gravity: regulation and lag ------------------------------------------------------------


def test_pd_gravity_regulates_to_a_constant_target_with_no_steady_state_error() -> None:
    plant = load_model("arm2.xml")  # with its joint damping: the believed model has none
    target = np.array([0.8, 1.0])
    reference = StepReference.constant(target)
    # Per joint: about critically damped on each joint's own inertia (1.2 and 0.08 kg·m² here).
    gains = TrackingGains([100.0, 20.0], [20.0, 2.5])
    controller = PdGravity(gains, RigidBodyDynamics(plant), reference, H)
    trace = run(plant, controller, reference, target - 0.2, 2.0)
    final = np.abs(error_of(trace)[-1])
    # measured 7e-7 rad after 2 s, still shrinking: the damping the believed model lacks only
    # slows the approach (at rest it exerts no torque).
    assert np.all(final < 1e-5), (
        f"ĝ(q) is exact, so the arm should settle on q_d: error {final} rad"
    )


def tracking_rms(controller_type: type, gains: TrackingGains, omega_rad_s: float) -> np.ndarray:
    """RMS error [rad] per joint of arm2 tracking a sine, over 1–3 s (after the start)."""
    plant = load_model("arm2.xml")
    home = HOME["arm2.xml"]
    reference = SineReference(home, 0.3, omega_rad_s)
    controller = controller_type(gains, RigidBodyDynamics(plant), reference, H)
    trace = run(plant, controller, reference, home, 3.0)
    late = error_of(trace)[trace.t_s >= 1.0]
    return np.sqrt(np.mean(late**2, axis=0))


def test_pd_gravity_lags_a_moving_reference_more_the_faster_it_moves() -> None:
    gains = TrackingGains(200.0, 30.0)
    slow, fast = (tracking_rms(PdGravity, gains, omega) for omega in (1.0, 2.0))
    assert np.all(fast > 1.5 * slow), (
        f"at twice the frequency the RMS error should grow: {slow} rad → {fast} rad"
    )
    feedforward = tracking_rms(PdFeedforward, gains, 2.0)
    assert np.all(feedforward < fast / 2), (
        f"feeding M q̈_d + C q̇_d forward should remove most of the lag: {fast} → {feedforward} rad"
    )


# -- model error and the robust term -------------------------------------------------------------


def tracking_under_model_error(
    mass_error_pct: float = 0.0,
    robust: RobustGains | None = None,
    plant_payload_kg: float = 0.0,
) -> Trace:
    """arm2 (with its damping) tracking a 3 rad/s sine under computed torque (robust if given),
    the controller's model off by ``mass_error_pct`` and the plant carrying an unknown payload."""
    nominal = load_model("arm2.xml")
    plant = with_payload(nominal, plant_payload_kg)
    home = HOME["arm2.xml"]
    reference = SineReference(home - 0.3, 0.4, 3.0)
    dynamics = RigidBodyDynamics(believed_model(nominal, mass_error_pct))
    gains = TrackingGains(KP, KD)
    controller = (
        ComputedTorque(gains, dynamics, reference, H)
        if robust is None
        else RobustComputedTorque(gains, robust, dynamics, reference, H)
    )
    return run(plant, controller, reference, home - 0.3, 2.0)


def peak_error(trace: Trace) -> float:
    return float(np.max(np.abs(error_of(trace))))


def test_the_computed_torque_error_stays_bounded_and_grows_with_the_model_error() -> None:
    peaks = [peak_error(tracking_under_model_error(pct)) for pct in (0, -20, -40)]
    # measured: 0.020 (the unmodelled damping alone), 0.096, 0.210 rad
    assert peaks[0] < peaks[1] < peaks[2] < 0.3, (
        f"a model 0, 20, 40 % too light should give a growing, bounded error: {peaks} rad"
    )


#: The robust term's gains: ρ bounds the acceleration the 20 % error gets wrong [rad/s²];
#: Λ = √Kp, so that Kd = Λ + K and Kp = K Λ with K = 10 (the module docstring's sliding loop).
RHO, LAM = 10.0, 10.0


def test_the_robust_term_cuts_the_error_a_mass_error_causes() -> None:
    plain = peak_error(tracking_under_model_error(-20))
    robust_trace = tracking_under_model_error(-20, RobustGains(RHO, LAM, 0.1))
    robust = peak_error(robust_trace)
    assert robust < plain / 5, (
        f"ρ = {RHO} rad/s² should cut the peak error at least 5×: {plain:.3g} → {robust:.3g} rad "
        "(measured 10×)"
    )
    assert_unsaturated(robust_trace, load_model("arm2.xml"))


def test_a_thinner_boundary_layer_tracks_tighter_but_chatters() -> None:
    # Inside the layer ṡ = −(K + ρ/φ) s − η is a high-gain loop; once (K + ρ/φ)·H passes 2 the
    # sampled loop cannot hold s in the layer and u_r switches from period to period: φ = 0.1
    # gives 0.11, φ = 0.003 gives 3.3.
    results = {}
    for phi in (0.1, 0.003):
        trace = tracking_under_model_error(-20, RobustGains(RHO, LAM, phi))
        late = trace.t_s >= 1.0
        results[phi] = (
            float(np.max(np.abs(error_of(trace)[late]))),
            float(np.sum(chattering(trace.tau_command[late], H, above_hz=20.0))),
        )
    (thick_error, thick_chatter), (thin_error, thin_chatter) = results[0.1], results[0.003]
    assert thin_error < thick_error / 3, (
        f"φ 0.1 → 0.003 rad/s should track tighter: {thick_error:.3g} → {thin_error:.3g} rad "
        "(measured 17×)"
    )
    assert thin_chatter > 1.0 > 1e3 * thick_chatter, (
        f"the torque's power above 20 Hz should jump: {thick_chatter:.3g} → {thin_chatter:.3g} N²·m²"
    )


def test_a_payload_the_controller_does_not_know_needs_a_large_enough_rho() -> None:
    peaks = [peak_error(tracking_under_model_error(plant_payload_kg=kg)) for kg in (0.1, 0.2, 0.4)]
    assert peaks[0] < peaks[1] < peaks[2], f"0.1, 0.2, 0.4 kg should err more and more: {peaks}"
    # 0.2 kg at the tip asks ~0.2·9.81·0.9 N·m of the elbow (M ≈ 0.08 kg·m²): tens of rad/s².
    plain = peaks[1]
    too_small = peak_error(tracking_under_model_error(0.0, RobustGains(10.0, LAM, 0.1), 0.2))
    enough = peak_error(tracking_under_model_error(0.0, RobustGains(30.0, LAM, 0.1), 0.2))
    assert too_small > plain / 3, (
        f"ρ = 10 rad/s² is below the payload's error and should help little: {plain:.3g} → "
        f"{too_small:.3g} rad (measured 2.2×)"
    )
    assert enough < plain / 10, (
        f"ρ = 30 rad/s² bounds it and should cut the peak error at least 10×: {plain:.3g} → "
        f"{enough:.3g} rad (measured 31×)"
    )
