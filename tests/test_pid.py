"""The discrete PID law in isolation (hand-made observations), and the gravity model g(q).

Every expected value is computed here from the textbook law: P = kp·e, I = ki·h·Σe,
d_k = d_{k−1} + α((x_k − x_{k−1})/h − d_{k−1}) with α = h/(h + 1/(2π f_c)), u = sat(P + I + D).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lab.controllers import (
    Command,
    GravityModel,
    Observation,
    Pid,
    PidGains,
    PidOptions,
)
from lab.errors import LabError
from lab.sim import load_model

H = 0.001  # control period [s]
MGL = 1.0 * 9.81 * 0.5  # joint.xml: m g l [N·m]


def observe(q: float, q_ref: float, t_s: float = 0.0) -> Observation:
    """One joint's observation: measured angle q [rad], reference q_ref [rad]."""
    return Observation(t_s, np.array([q]), np.zeros(1), np.array([q_ref]), np.zeros(1))


def feed(pid: Pid, errors: list[float], feedforward_nm: float | None = None) -> list[Command]:
    """Feed errors e = q_ref − q with q_ref = 0 (so q = −e) and return each command."""
    ff = None if feedforward_nm is None else np.array([feedforward_nm])
    return [pid.compute(observe(-e, 0.0, k * pid.dt_s), ff) for k, e in enumerate(errors)]


def alpha_of(dt_s: float, cutoff_hz: float) -> float:
    """The backward-Euler low-pass factor, from its definition."""
    return dt_s / (dt_s + 1.0 / (2.0 * math.pi * cutoff_hz))


# -- proportional and integral --------------------------------------------------------------------


@pytest.mark.parametrize("error", [0.3, -1.25, 0.0])
def test_p_only_output_is_kp_times_the_error(error: float) -> None:
    kp = 17.5
    pid = Pid(PidGains(kp), H)
    command = pid.compute(observe(0.4, 0.4 + error))
    assert command.tau[0] == pytest.approx(kp * error, abs=1e-12), (
        f"with Ki = Kd = 0 the torque is Kp·e = {kp}·{error} = {kp * error:.6g} N·m, "
        f"got {command.tau[0]:.6g} N·m"
    )
    assert command.terms["p"][0] == pytest.approx(kp * error, abs=1e-12), "the P term is Kp·e"


def test_integrator_after_n_constant_error_samples_is_ki_h_n_e() -> None:
    ki, error, n = 40.0, 0.2, 250
    pid = Pid(PidGains(kp=0.0, ki=ki), H)
    commands = feed(pid, [error] * n)
    expected = ki * H * n * error
    assert pid.integral_nm[0] == pytest.approx(expected, rel=1e-12), (
        f"after {n} samples of e = {error} rad the integrator holds Ki·h·N·e = {expected:.6g} N·m, "
        f"got {pid.integral_nm[0]:.6g} N·m"
    )
    assert commands[-1].terms["i"][0] == pytest.approx(expected, rel=1e-12), "the I term"
    assert commands[-1].tau[0] == pytest.approx(expected, rel=1e-12), "with Kp = Kd = 0, u = I"


def test_integral_nm_is_a_copy_of_the_state() -> None:
    pid = Pid(PidGains(kp=0.0, ki=10.0), H)
    feed(pid, [1.0] * 3)
    state = pid.integral_nm
    state[0] = 99.0
    assert pid.integral_nm[0] == pytest.approx(10.0 * H * 3), "mutating the copy must not leak"


def test_reset_zeroes_the_integrator_and_forgets_the_previous_sample() -> None:
    pid = Pid(PidGains(kp=0.0, ki=10.0, kd=1.0), H)
    feed(pid, [1.0, 2.0, 3.0])
    pid.reset()
    first = pid.compute(observe(-5.0, 0.0))
    assert pid.integral_nm[0] == pytest.approx(10.0 * H * 5.0), "the integrator restarts from 0"
    assert first.terms["d"][0] == 0.0, (
        f"after reset there is no previous sample to differentiate: D should be 0, "
        f"got {first.terms['d'][0]:.6g} N·m"
    )


# -- derivative filter ---------------------------------------------------------------------------


@pytest.mark.parametrize("cutoff_hz", [20.0, 100.0, None])
def test_derivative_of_a_ramp_follows_the_first_order_recursion(cutoff_hz: float | None) -> None:
    kd, slope, n = 2.0, 3.0, 60  # e(t) = slope · t
    alpha = 1.0 if cutoff_hz is None else alpha_of(H, cutoff_hz)
    pid = Pid(PidGains(kp=0.0, kd=kd), H, PidOptions(derivative_cutoff_hz=cutoff_hz))
    d_terms = np.array([c.terms["d"][0] for c in feed(pid, [slope * k * H for k in range(n)])])
    k = np.arange(n)
    # The first sample has no predecessor (d = 0); from then on the raw difference is the slope,
    # and d_k = slope · (1 − (1 − α)^k) solves the recursion.
    expected = kd * slope * (1.0 - (1.0 - alpha) ** k)
    np.testing.assert_allclose(
        d_terms,
        expected,
        rtol=1e-9,
        atol=1e-9,
        err_msg=f"D on a ramp of {slope} rad/s with α = {alpha:.4f} should rise as "
        f"Kd·slope·(1 − (1 − α)^k) towards {kd * slope} N·m",
    )


@pytest.mark.parametrize("cutoff_hz", [5.0, 50.0, None])
def test_derivative_of_an_error_step_decays_geometrically_by_one_minus_alpha(
    cutoff_hz: float | None,
) -> None:
    kd, step, n = 0.5, 0.2, 40
    alpha = 1.0 if cutoff_hz is None else alpha_of(H, cutoff_hz)
    pid = Pid(PidGains(kp=0.0, kd=kd), H, PidOptions(derivative_cutoff_hz=cutoff_hz))
    d_terms = np.array([c.terms["d"][0] for c in feed(pid, [0.0] + [step] * (n - 1))])
    k = np.arange(n)
    expected = np.where(k >= 1, kd * alpha * step / H * (1.0 - alpha) ** np.maximum(k - 1, 0), 0.0)
    np.testing.assert_allclose(
        d_terms,
        expected,
        rtol=1e-9,
        atol=1e-12,
        err_msg=f"after a step of {step} rad the filtered derivative should jump to "
        f"Kd·α·Δe/h = {kd * alpha * step / H:.4g} N·m and decay by (1 − α) = {1 - alpha:.4f} a sample",
    )


def test_no_cutoff_means_the_raw_backward_difference() -> None:
    kd = 1.5
    pid = Pid(PidGains(kp=0.0, kd=kd), H, PidOptions(derivative_cutoff_hz=None))
    errors = [0.0, 0.1, 0.05, 0.3, 0.3]
    d_terms = [c.terms["d"][0] for c in feed(pid, errors)]
    expected = [0.0] + [kd * (b - a) / H for a, b in zip(errors, errors[1:], strict=False)]
    np.testing.assert_allclose(
        d_terms, expected, rtol=1e-9, atol=1e-9, err_msg="with no filter D = Kd·(e_k − e_{k−1})/h"
    )


# -- derivative kick -----------------------------------------------------------------------------


@pytest.mark.parametrize("cutoff_hz", [100.0, None])
def test_derivative_on_error_kicks_by_kd_dr_over_h_alpha_at_a_reference_step(
    cutoff_hz: float | None,
) -> None:
    kd, step = 1.0, 0.8
    alpha = 1.0 if cutoff_hz is None else alpha_of(H, cutoff_hz)
    pid = Pid(PidGains(kp=0.0, kd=kd), H, PidOptions(derivative_cutoff_hz=cutoff_hz))
    pid.compute(observe(0.0, 0.0, 0.0))
    kick = pid.compute(observe(0.0, step, H)).terms["d"][0]
    expected = kd * step / H * alpha
    assert kick == pytest.approx(expected, rel=1e-9), (
        f"a reference step of {step} rad with the joint still should kick the D term by "
        f"Kd·Δr/h·α = {expected:.4g} N·m, got {kick:.4g} N·m"
    )


def test_derivative_on_measurement_does_not_kick_at_a_reference_step() -> None:
    options = PidOptions(derivative_on_measurement=True, derivative_cutoff_hz=100.0)
    pid = Pid(PidGains(kp=0.0, kd=1.0), H, options)
    pid.compute(observe(0.0, 0.0, 0.0))
    kick = pid.compute(observe(0.0, 0.8, H)).terms["d"][0]
    assert kick == 0.0, f"the joint did not move, so D on measurement should be 0, got {kick:.4g}"


def test_derivative_on_measurement_differentiates_minus_q() -> None:
    kd = 2.0
    options = PidOptions(derivative_on_measurement=True, derivative_cutoff_hz=None)
    pid = Pid(PidGains(kp=0.0, kd=kd), H, options)
    pid.compute(observe(0.10, 1.0))
    d = pid.compute(observe(0.13, 1.0, H)).terms["d"][0]
    expected = -kd * (0.13 - 0.10) / H
    assert d == pytest.approx(expected, rel=1e-9), (
        f"q rose 0.03 rad in one period, so D = −Kd·Δq/h = {expected:.4g} N·m, got {d:.4g}"
    )


# -- saturation and anti-windup ------------------------------------------------------------------


@pytest.mark.parametrize("error", [10.0, -10.0, 0.01])
def test_output_is_clipped_at_plus_minus_the_limit(error: float) -> None:
    kp, limit = 5.0, 2.0
    pid = Pid(PidGains(kp), H, PidOptions(output_limit_nm=limit))
    tau = pid.compute(observe(0.0, error)).tau[0]
    expected = min(max(kp * error, -limit), limit)
    assert tau == pytest.approx(expected, abs=1e-12), (
        f"Kp·e = {kp * error:.4g} N·m clipped to ±{limit} N·m is {expected:.4g}, got {tau:.4g}"
    )


def test_without_anti_windup_the_integrator_keeps_growing_while_saturated() -> None:
    ki, n = 50.0, 100
    pid = Pid(PidGains(kp=0.0, ki=ki), H, PidOptions(output_limit_nm=1.0))
    commands = feed(pid, [1.0] * n)
    assert pid.integral_nm[0] == pytest.approx(ki * H * n), "with no anti-windup I = Ki·h·N·e"
    assert commands[-1].tau[0] == pytest.approx(1.0), "while the output stays at the limit"


def test_clamping_freezes_the_integrator_while_saturated_and_integrates_when_the_error_reverses() -> (
    None
):
    ki, h, limit = 50.0, 0.01, 1.2  # Ki·h = 0.5 N·m per rad of error per sample
    pid = Pid(PidGains(kp=0.0, ki=ki), h, PidOptions(output_limit_nm=limit, anti_windup="clamping"))
    # Two samples of e = 1 fit under the limit: I = 0.5, 1.0. The third would give 1.5 > 1.2.
    feed(pid, [1.0, 1.0])
    assert pid.integral_nm[0] == pytest.approx(1.0), "two unsaturated samples integrate normally"
    feed(pid, [1.0] * 20)
    assert pid.integral_nm[0] == pytest.approx(1.0), (
        f"saturated in the direction of the error, the integrator should stay at 1.0 N·m, "
        f"got {pid.integral_nm[0]:.4g} N·m"
    )
    # A feedforward keeps the output saturated; the error now pulls the other way.
    commands = feed(pid, [-1.0] * 3, feedforward_nm=5.0)
    assert all(c.tau[0] == pytest.approx(limit) for c in commands), "still saturated high"
    assert pid.integral_nm[0] == pytest.approx(1.0 - 3 * ki * h * 1.0), (
        f"a reversed error drives the output out of saturation, so it integrates again: "
        f"1.0 − 3·0.5 = −0.5 N·m expected, got {pid.integral_nm[0]:.4g} N·m"
    )


def test_clamping_also_freezes_the_integrator_when_saturated_low() -> None:
    pid = Pid(
        PidGains(kp=10.0, ki=50.0), H, PidOptions(output_limit_nm=1.0, anti_windup="clamping")
    )
    feed(pid, [-1.0] * 50)
    assert pid.integral_nm[0] == 0.0, (
        f"Kp·e = −10 N·m saturates at −1 N·m from the first sample, so a clamped integrator "
        f"should never move; got {pid.integral_nm[0]:.4g} N·m"
    )


@pytest.mark.parametrize("tracking_time_s", [0.05, 0.5])
def test_back_calculation_pulls_the_integrator_back_by_h_over_tt_times_the_excess(
    tracking_time_s: float,
) -> None:
    kp, ki, limit, error = 10.0, 5.0, 1.0, 1.0
    options = PidOptions(
        output_limit_nm=limit, anti_windup="back_calculation", tracking_time_s=tracking_time_s
    )
    pid = Pid(PidGains(kp, ki), H, options)
    expected = 0.0
    for k in range(30):
        pid.compute(observe(0.0, error, k * H))
        candidate = expected + ki * H * error
        u = kp * error + candidate
        expected = candidate + H / tracking_time_s * (min(max(u, -limit), limit) - u)
    assert pid.integral_nm[0] == pytest.approx(expected, rel=1e-9), (
        f"I_k = I_{{k−1}} + Ki·h·e + h/Tt·(sat(u) − u) with Tt = {tracking_time_s} s gives "
        f"{expected:.6g} N·m after 30 saturated samples, got {pid.integral_nm[0]:.6g} N·m"
    )


def test_back_calculation_default_tracking_time_is_sqrt_ti_td() -> None:
    kp, ki, kd, limit = 10.0, 5.0, 0.4, 1.0
    ti, td = kp / ki, kd / kp
    tracking_time_s = math.sqrt(ti * td)
    pid = Pid(
        PidGains(kp, ki, kd), H, PidOptions(output_limit_nm=limit, anti_windup="back_calculation")
    )
    pid.compute(observe(0.0, 1.0))  # first sample: D = 0 (no predecessor)
    u = kp * 1.0 + ki * H * 1.0
    expected = ki * H + H / tracking_time_s * (limit - u)
    assert pid.integral_nm[0] == pytest.approx(expected, rel=1e-9), (
        f"the default Tt is √(Ti·Td) = √({ti:g}·{td:g}) = {tracking_time_s:.4g} s, which gives "
        f"I = {expected:.6g} N·m after one saturated sample; got {pid.integral_nm[0]:.6g} N·m"
    )


def test_back_calculation_leaves_a_controller_without_integral_action_without_an_integral() -> None:
    pid = Pid(
        PidGains(kp=100.0, ki=0.0),
        H,
        PidOptions(output_limit_nm=1.0, anti_windup="back_calculation"),
    )
    feed(pid, [1.0] * 10)
    after = pid.compute(observe(0.0, 0.0, 10 * H)).tau[0]
    assert after == pytest.approx(0.0, abs=1e-12), (
        f"a P controller (Ki = 0) at zero error should command 0 N·m after saturating, "
        f"but the back-calculated integrator left {after:.4g} N·m"
    )


# -- bumpless gain changes -----------------------------------------------------------------------


def test_changing_ki_between_calls_is_bumpless_for_the_integral_state() -> None:
    kp, error = 4.0, 0.5
    pid = Pid(PidGains(kp, ki=10.0), H)
    before = feed(pid, [error] * 100)[-1].tau[0]
    held = pid.integral_nm[0]
    pid.gains = PidGains(kp, ki=30.0)
    assert pid.integral_nm[0] == held, "changing a gain must not touch the integral state"
    after = pid.compute(observe(-error, 0.0)).tau[0]
    assert after - before == pytest.approx(30.0 * H * error, rel=1e-9), (
        f"after tripling Ki the torque should move by only one new integration step "
        f"(Ki·h·e = {30.0 * H * error:.4g} N·m), not jump; it moved {after - before:.4g} N·m"
    )


# -- validation ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "shown"),
    [
        (lambda: PidOptions(derivative_cutoff_hz=0.0), "0.0"),
        (lambda: PidOptions(derivative_cutoff_hz=-5.0), "-5.0"),
        (lambda: PidOptions(derivative_cutoff_hz=math.nan), "nan"),
        (lambda: PidOptions(output_limit_nm=0.0), "0.0"),
        (lambda: PidOptions(output_limit_nm=-2.0), "-2.0"),
        (lambda: PidOptions(anti_windup="sometimes"), "'sometimes'"),  # type: ignore[arg-type]
        (lambda: Pid(PidGains(1.0), dt_s=0.0), "0.0"),
        (lambda: Pid(PidGains(1.0), dt_s=-0.001), "-0.001"),
    ],
)
def test_bad_options_raise_lab_error_naming_the_value(make: object, shown: str) -> None:
    with pytest.raises(LabError) as raised:
        make()  # type: ignore[operator]
    assert shown in str(raised.value), (
        f"the message should show the bad value {shown}: {raised.value}"
    )


@pytest.mark.parametrize("tracking_time_s", [0.0, -0.1])
def test_non_positive_tracking_time_raises_lab_error(tracking_time_s: float) -> None:
    with pytest.raises(LabError, match=str(tracking_time_s)):
        PidOptions(anti_windup="back_calculation", tracking_time_s=tracking_time_s)


# -- gravity model -------------------------------------------------------------------------------


@pytest.mark.parametrize("q", [0.0, 0.3, math.pi / 2, 2.0, -1.1, math.pi])
def test_gravity_torque_of_the_joint_is_mgl_sin_q(q: float) -> None:
    torque = GravityModel(load_model("joint.xml")).torque(np.array([q]))
    assert torque[0] == pytest.approx(MGL * math.sin(q), abs=1e-12), (
        f"g(q) of joint.xml is m g l sin q = {MGL}·sin({q:.3f}) = {MGL * math.sin(q):.6g} N·m, "
        f"got {torque[0]:.6g} N·m"
    )


def test_gravity_torque_of_arm2_equals_mujoco_bias_at_rest() -> None:
    model = load_model("arm2.xml")
    gravity = GravityModel(model)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(11)
    for q in rng.uniform(-math.pi, math.pi, size=(10, 2)):
        data.qpos[:] = q
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(
            gravity.torque(q),
            data.qfrc_bias,
            rtol=1e-12,
            atol=1e-12,
            err_msg=f"g(q) at q = {q} should be MuJoCo's qfrc_bias with q̇ = 0",
        )


def test_gravity_model_ignores_a_payload_added_to_the_model_afterwards() -> None:
    model = load_model("joint.xml")
    gravity = GravityModel(model)
    model.body_mass[model.body("payload").id] = 1.0
    torque = gravity.torque(np.array([1.0]))[0]
    assert torque == pytest.approx(MGL * math.sin(1.0), abs=1e-12), (
        f"the model was copied at construction, so a later payload is unmodelled: "
        f"expected {MGL * math.sin(1.0):.6g} N·m, got {torque:.6g} N·m"
    )


# -- the one-joint fast path ------------------------------------------------------------------------

ONE_JOINT_CASES = [
    (PidGains(20.0, 5.0, 1.0), PidOptions()),
    (PidGains(20.0, 50.0, 1.0), PidOptions(derivative_cutoff_hz=100.0, output_limit_nm=3.0)),
    (
        PidGains(40.0, 80.0, 2.0),
        PidOptions(derivative_on_measurement=True, anti_windup="clamping", output_limit_nm=2.0),
    ),
    (
        PidGains(40.0, 80.0, 2.0),
        PidOptions(derivative_cutoff_hz=30.0, anti_windup="back_calculation", output_limit_nm=2.0),
    ),
]


@pytest.mark.parametrize(("gains", "options"), ONE_JOINT_CASES)
@pytest.mark.parametrize("with_feedforward", [False, True])
def test_the_one_joint_pid_gives_the_same_floats_as_each_joint_of_the_n_joint_loop(
    gains: PidGains, options: PidOptions, with_feedforward: bool
) -> None:
    # A one-joint Pid runs its law on scalars, an n-joint one in a loop over lists; the joints
    # are independent loops, so joint k of a 2-joint PID is a 1-joint PID on joint k's signals.
    rng = np.random.default_rng(3)
    pair = Pid(gains, H, options, n_joints=2)
    singles = [Pid(gains, H, options) for _ in range(2)]
    for k in range(400):
        q, q_ref = rng.normal(0.0, 0.3, 2), np.where(k < 100, 0.0, [1.0, -0.7])
        ff = rng.normal(0.0, 1.0, 2) if with_feedforward else None
        both = pair.compute(
            Observation(k * H, q, np.zeros(2), q_ref, np.zeros(2)), None if ff is None else ff
        )
        for j, single in enumerate(singles):
            one = single.compute(
                Observation(k * H, q[j : j + 1], np.zeros(1), q_ref[j : j + 1], np.zeros(1)),
                None if ff is None else ff[j : j + 1],
            )
            assert one.tau.tolist() == [both.tau[j]], f"τ of joint {j} at sample {k}"
            assert list(one.terms) == list(both.terms), "the same terms"
            for name in both.terms:
                assert one.terms[name].tolist() == [both.terms[name][j]], f"{name} of joint {j}"
        assert singles[0].integral_nm.tolist() + singles[1].integral_nm.tolist() == (
            pair.integral_nm.tolist()
        ), "the same integrator states"


def test_a_feedforward_given_as_a_list_of_floats_equals_the_same_as_an_array() -> None:
    as_list, as_array = Pid(PidGains(20.0, 5.0, 1.0), H), Pid(PidGains(20.0, 5.0, 1.0), H)
    for k in range(50):
        obs = observe(0.01 * k, 1.0, k * H)
        a = as_list.compute(obs, [0.5 + 0.01 * k])
        b = as_array.compute(obs, np.array([0.5 + 0.01 * k]))
        assert a.tau.tolist() == b.tau.tolist() and a.terms["gravity"].tolist() == [0.5 + 0.01 * k]


def test_gravity_torque_values_are_the_gravity_torque_as_floats() -> None:
    gravity = GravityModel(load_model("arm2.xml"))
    for q in np.random.default_rng(5).uniform(-math.pi, math.pi, size=(10, 2)):
        values = gravity.torque_values(q)
        assert type(values) is list and values == gravity.torque(q).tolist(), f"at q = {q}"
