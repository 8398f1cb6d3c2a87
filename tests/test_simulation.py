"""The plant around the controller: actuator lag, delay, noise, disturbances, saturation, blow-ups.

The joint (assets/joint.xml): I q̈ + b q̇ + m g l sin q = τ, with I = 0.26 kg·m²,
b = 0.1 N·m·s/rad, m g l = 4.905 N·m, l = 0.5 m; q = 0 hangs straight down.
"""

from __future__ import annotations

import csv
import io
import logging
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import mujoco
import numpy as np
import pytest

from lab.controllers import Command, Observation, Pid, PidGains
from lab.errors import LabError
from lab.sim import (
    Divergence,
    PayloadChange,
    Push,
    Simulation,
    SimulationConfig,
    SimulationResult,
    StepReference,
    TorqueStep,
    load_model,
)
from lab.sim.divergence import DivergenceLimits, check_state
from lab.sim.trace import TraceRecorder

INERTIA = 0.26  # [kg·m²] about the hinge
DAMPING = 0.1  # [N·m·s/rad]
G, LENGTH, MASS = 9.81, 0.5, 1.0
MGL = MASS * G * LENGTH  # [N·m]
H = 0.001  # control period at 1 kHz [s]


@dataclass
class Stub:
    """A controller returning ``law(observation)`` and remembering every observation."""

    law: object = lambda observation: 0.0
    dt_s: float = H
    seen: list[Observation] = field(default_factory=list)

    def reset(self) -> None:
        self.seen.clear()

    def compute(self, observation: Observation) -> Command:
        self.seen.append(observation)
        return Command(np.array([self.law(observation)], dtype=float))  # type: ignore[operator]


class Run(NamedTuple):
    simulation: Simulation
    result: SimulationResult
    stub: Stub


def simulate(
    law: object = lambda observation: 0.0,
    duration_s: float = 0.2,
    initial_q_rad: float = 0.0,
    **config: object,
) -> Run:
    """Run joint.xml under a stub controller from rest at ``initial_q_rad``; q_ref stays 0."""
    stub = Stub(law)
    simulation = Simulation(
        load_model("joint.xml"),
        stub,
        StepReference.constant(0.0),
        SimulationConfig(**config),  # type: ignore[arg-type]
        initial_q_rad=initial_q_rad,
    )
    return Run(simulation, simulation.run(duration_s), stub)


# -- actuator lag --------------------------------------------------------------------------------


@pytest.mark.parametrize("lag_s", [0.005, 0.02])
def test_applied_torque_after_a_commanded_step_follows_one_minus_exp_minus_t_over_ta(
    lag_s: float,
) -> None:
    command_nm = 3.0
    run = simulate(lambda o: command_nm, duration_s=5 * lag_s, actuator_lag_s=lag_s)
    trace = run.result.trace
    # The command is held over each period; the lag's exact discretisation reaches, at the end
    # of the period that starts at t_k, the continuous value at t_k + h.
    expected = command_nm * (1.0 - np.exp(-(trace.t_s + H) / lag_s))
    np.testing.assert_allclose(
        trace.tau[:, 0],
        expected,
        rtol=1e-9,
        err_msg=f"T_a τ̇ + τ = τ_cmd: a {command_nm} N·m step should give "
        f"{command_nm}·(1 − exp(−t/{lag_s})) N·m",
    )
    at_ta = np.interp(lag_s, trace.t_s + H, trace.tau[:, 0]) / command_nm
    assert at_ta == pytest.approx(1.0 - math.exp(-1.0), abs=1e-3), (
        f"after one time constant the torque should reach 63.2 % of the command, got {at_ta:.1%}"
    )


def test_no_actuator_lag_applies_the_command_at_once() -> None:
    run = simulate(lambda o: 3.0, duration_s=0.01)
    tau = run.result.trace.tau[:, 0]
    np.testing.assert_array_equal(tau, 3.0, "with T_a = 0 the motor applies the command directly")


def test_mujoco_applies_the_recorded_torque() -> None:
    run = simulate(lambda o: 2.5, duration_s=0.03, actuator_lag_s=0.01)
    trace = run.result.trace
    assert run.simulation.data.actuator_force[0] == pytest.approx(trace.tau[-1, 0], rel=1e-12), (
        f"MuJoCo's actuator force {run.simulation.data.actuator_force[0]:.6g} N·m should equal the "
        f"last recorded torque {trace.tau[-1, 0]:.6g} N·m"
    )


# -- sensor --------------------------------------------------------------------------------------


@pytest.mark.parametrize("delay_s", [0.0, 0.005, 0.0204])
def test_measurement_delay_shifts_q_measured_by_whole_samples(delay_s: float) -> None:
    run = simulate(duration_s=0.3, initial_q_rad=1.0, measurement_delay_s=delay_s)
    trace = run.result.trace
    shift = round(delay_s / H)
    q, q_measured = trace.q[:, 0], trace.q_measured[:, 0]
    np.testing.assert_array_equal(
        q_measured[shift:],
        q[: len(q) - shift],
        f"a delay of {delay_s} s is {shift} samples: q_measured[k] should be q[k − {shift}]",
    )
    np.testing.assert_array_equal(
        q_measured[:shift], q[0], "before the first delayed sample arrives the sensor reads q(0)"
    )
    qd_seen = np.array([o.qd[0] for o in run.stub.seen])
    np.testing.assert_array_equal(
        qd_seen[shift:], trace.qd[: len(q) - shift, 0], "the measured velocity is delayed alike"
    )
    assert np.ptp(q) > 0.5, "the joint should swing, or the comparison proves nothing"


def test_seeded_noise_is_reproducible_and_has_the_requested_std() -> None:
    std, n = 0.01, 4000
    noise = []
    for seed in (7, 7, 8):
        run = simulate(duration_s=n * H, noise_std_rad=std, seed=seed)
        trace = run.result.trace
        noise.append(trace.q_measured[:, 0] - trace.q[:, 0])
    np.testing.assert_array_equal(noise[0], noise[1], "the same seed must give the same noise")
    assert not np.array_equal(noise[0], noise[2]), "a different seed should give different noise"
    measured = float(np.std(noise[0], ddof=1))
    # The sample standard deviation has a relative standard error of 1/√(2(n − 1)).
    tolerance = 4.0 * std / math.sqrt(2.0 * (n - 1))
    assert abs(measured - std) < tolerance, (
        f"noise std should be {std} rad ± {tolerance:.2g} (4 standard errors), got {measured:.5f}"
    )
    mean = float(np.mean(noise[0]))
    assert abs(mean) < 4.0 * std / math.sqrt(n), f"the noise should have zero mean, got {mean:.2g}"


def test_noise_does_not_disturb_the_true_angle_under_a_zero_controller() -> None:
    run = simulate(duration_s=0.2, noise_std_rad=0.01)
    q = run.result.trace.q[:, 0]
    assert np.max(np.abs(q)) == 0.0, f"hanging at rest with no torque, q should stay 0: {q.max()}"


# -- disturbances --------------------------------------------------------------------------------


def test_a_push_changes_the_angular_momentum_by_the_impulse() -> None:
    torque_nm, duration_s, start_s = 2.0, 0.01, 0.05
    run = simulate(
        duration_s=start_s + duration_s + 0.001,
        disturbances=(Push(start_s, torque_nm, duration_s),),
    )
    trace = run.result.trace
    pushed = np.count_nonzero(trace.tau_external[:, 0])
    assert pushed == round(duration_s / H), f"a {duration_s} s push spans 10 periods, not {pushed}"
    impulse = torque_nm * duration_s
    q_end, qd_end = run.simulation.q_rad[0], run.simulation.qd_rad_s[0]
    momentum = INERTIA * qd_end
    # During the pulse the joint moves a little: gravity and damping take at most this back.
    tolerance = (MGL * abs(q_end) + DAMPING * abs(qd_end)) * duration_s
    assert abs(momentum - impulse) <= tolerance, (
        f"a push of {torque_nm} N·m for {duration_s} s gives I·Δq̇ ≈ τ·Δt = {impulse:.5f} N·m·s "
        f"(± {tolerance:.1e} for gravity and damping); got {momentum:.5f} N·m·s"
    )
    assert tolerance < 0.01 * impulse, (
        "the pulse should be short enough for the impulse to dominate"
    )


def test_a_torque_step_with_no_controller_settles_where_gravity_balances_it() -> None:
    load_nm = 2.0
    run = simulate(duration_s=40.0, disturbances=(TorqueStep(0.0, load_nm),))
    expected = math.asin(load_nm / MGL)
    q_end = run.simulation.q_rad[0]
    assert q_end == pytest.approx(expected, abs=1e-3), (
        f"a {load_nm} N·m load settles where m g l sin q = τ_L, q = asin({load_nm}/{MGL}) = "
        f"{expected:.4f} rad; the joint ended at {q_end:.4f} rad"
    )
    assert abs(run.simulation.qd_rad_s[0]) < 1e-2, "and it should be almost at rest by then"


@pytest.mark.parametrize("payload_kg", [0.3, 1.5])
def test_a_payload_adds_mp_g_l_sin_q_to_the_gravity_torque(payload_kg: float) -> None:
    run = simulate(duration_s=0.01, disturbances=(PayloadChange(0.0, payload_kg),))
    nominal = load_model("joint.xml")
    loaded = mujoco.MjData(run.simulation.model)
    bare = mujoco.MjData(nominal)
    for q in (0.4, 1.0, 2.5, -0.7):
        for model, data in ((run.simulation.model, loaded), (nominal, bare)):
            data.qpos[0], data.qvel[0] = q, 0.0
            mujoco.mj_forward(model, data)
        extra = loaded.qfrc_bias[0] - bare.qfrc_bias[0]
        expected = payload_kg * G * LENGTH * math.sin(q)
        assert extra == pytest.approx(expected, abs=1e-12), (
            f"a {payload_kg} kg payload at the tip (l = {LENGTH} m) adds m_p g l sin q = "
            f"{expected:.6g} N·m at q = {q} rad; MuJoCo computes {extra:.6g} N·m"
        )


def test_reset_removes_the_payload_again() -> None:
    run = simulate(duration_s=0.01, disturbances=(PayloadChange(0.0, 1.0),))
    body = run.simulation.model.body("payload").id
    assert run.simulation.model.body_mass[body] == 1.0, "the payload should be on after the change"
    run.simulation.reset()
    assert run.simulation.model.body_mass[body] == 0.0, "reset should restore the nominal mass"


def test_the_callers_model_never_gets_the_payload() -> None:
    model = load_model("joint.xml")
    config = SimulationConfig(disturbances=(PayloadChange(0.0, 1.0),))
    Simulation(model, Stub(), StepReference.constant(0.0), config).run(0.01)
    assert model.body_mass[model.body("payload").id] == 0.0, "the simulation works on a copy"


# -- live disturbances ---------------------------------------------------------------------------


def joint_simulation(**config: object) -> Simulation:
    """joint.xml at rest hanging down under a zero controller."""
    return Simulation(
        load_model("joint.xml"),
        Stub(),
        StepReference.constant(0.0),
        SimulationConfig(**config),  # type: ignore[arg-type]
    )


def test_a_live_push_acts_like_a_configured_one_and_shows_in_tau_external() -> None:
    push = Push(0.01, 2.0, 0.01)
    configured = joint_simulation(disturbances=(push,)).run(0.05).trace
    live = joint_simulation()
    live.live_disturbances = (push,)
    pushed = live.run(0.05).trace
    assert np.count_nonzero(pushed.tau_external[:, 0]) == 10, "a 10 ms push spans 10 periods"
    np.testing.assert_array_equal(pushed.tau_external, configured.tau_external)
    np.testing.assert_array_equal(pushed.q, configured.q, "the live push moves the joint alike")
    assert pushed.q[-1, 0] > 1e-4, "and it does move it"


def test_a_live_push_survives_a_new_config_and_a_lesson_never_sees_it() -> None:
    simulation = joint_simulation()
    push = Push(0.0, 2.0, 1.0)
    simulation.live_disturbances = (push,)
    simulation.config = SimulationConfig(torque_limit_nm=5.0)
    assert simulation.config.disturbances == (), "the live channel is not in the config"
    assert simulation.live_disturbances == (push,), "a new config keeps the live push"
    simulation.step()
    assert simulation.recorder.trace().tau_external[0, 0] == 2.0, "and it still acts"


def test_reset_clears_the_live_disturbances_and_their_torque() -> None:
    simulation = joint_simulation()
    simulation.live_disturbances = (Push(0.0, 2.0, 1.0),)
    simulation.step()
    simulation.reset()
    assert simulation.live_disturbances == ()
    simulation.step()
    assert simulation.recorder.trace().tau_external[0, 0] == 0.0
    assert simulation.data.qfrc_applied[0] == 0.0, "no torque is left acting on the joint"


def test_clearing_the_live_channel_stops_its_torque_at_once() -> None:
    simulation = joint_simulation()
    simulation.live_disturbances = (Push(0.0, 2.0, 1.0),)
    simulation.step()
    simulation.live_disturbances = ()
    simulation.step()
    trace = simulation.recorder.trace()
    assert trace.tau_external[1, 0] == 0.0 and simulation.data.qfrc_applied[0] == 0.0


def test_a_payload_is_no_live_disturbance() -> None:
    with pytest.raises(LabError, match="a payload change belongs in config.disturbances"):
        joint_simulation().live_disturbances = (PayloadChange(0.0, 1.0),)


# -- saturation ----------------------------------------------------------------------------------


def test_applied_torque_never_exceeds_the_torque_limit() -> None:
    limit = 3.0
    pid = Pid(PidGains(kp=200.0, kd=5.0), H)
    reference = StepReference(np.array([0.0]), np.array([2.0]), 0.05)
    config = SimulationConfig(torque_limit_nm=limit, actuator_lag_s=0.002)
    trace = Simulation(load_model("joint.xml"), pid, reference, config).run(1.0).trace
    peak_command = np.max(np.abs(trace.tau_command))
    peak_applied = np.max(np.abs(trace.tau))
    assert peak_command > 10 * limit, "the controller should ask for far more than the limit"
    assert peak_applied <= limit, f"|τ| should stay ≤ {limit} N·m, reached {peak_applied:.6g} N·m"
    assert peak_applied == pytest.approx(limit), "and the motor should use all of it"


def test_a_limit_above_the_hardware_range_is_capped_by_the_ctrlrange() -> None:
    run = simulate(lambda o: 1e6, duration_s=0.01, torque_limit_nm=80.0)
    tau = run.result.trace.tau
    assert np.max(tau) == pytest.approx(50.0), (
        f"joint.xml's motor is limited to ±50 N·m by its ctrlrange; got {np.max(tau):.6g} N·m"
    )


def test_a_torque_limit_scale_saturates_each_motor_at_that_fraction_of_its_own_rating() -> None:
    run = simulate(lambda o: 1e6, duration_s=0.01, torque_limit_scale=0.3)
    assert np.max(run.result.trace.tau) == pytest.approx(0.3 * 50.0), "30 % of joint.xml's 50 N·m"
    lower = simulate(lambda o: 1e6, duration_s=0.01, torque_limit_scale=0.3, torque_limit_nm=4.0)
    assert np.max(lower.result.trace.tau) == pytest.approx(4.0), "the lower of the two limits"


@pytest.mark.parametrize("scale", [0.0, -0.5, 1.5, math.nan])
def test_a_torque_limit_scale_outside_0_to_1_is_refused_with_its_value(scale: float) -> None:
    with pytest.raises(LabError, match=rf"torque_limit_scale={scale!r} must be in \(0, 1\]"):
        simulate(torque_limit_scale=scale)


# -- divergence ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "law",
    [lambda o: 1e3 * o.q[0], lambda o: 20.0 * o.qd[0]],
    ids=["positive position feedback", "negative damping"],
)
def test_an_unstable_controller_ends_the_run_with_a_divergence_not_an_exception(
    law: object,
) -> None:
    run = simulate(law, duration_s=600.0, initial_q_rad=0.1)
    result = run.result
    assert result.diverged, "an unstable loop should be stopped as diverged"
    assert isinstance(result.divergence, Divergence), "with a typed Divergence"
    assert result.divergence.reason, "that says why"
    assert result.divergence.time_s < 600.0, "before the end of the run"
    assert len(result.trace) > 0, "and keeps the trace up to the blow-up"
    assert np.all(np.isfinite(result.trace.q)), "the recorded trace stays finite"


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_a_controller_returning_nan_gives_a_divergence_mentioning_nan(value: float) -> None:
    run = simulate(lambda o: value, duration_s=0.1)
    result = run.result
    assert result.diverged, f"a torque of {value} should stop the run"
    assert "NaN" in result.divergence.reason, f"the reason should mention NaN: {result.divergence}"
    assert result.divergence.time_s == 0.0, "at the first control period"


def test_a_controller_commanding_the_wrong_number_of_torques_is_a_clear_error() -> None:
    stub = Stub()
    stub.compute = lambda observation: Command(np.zeros(2))  # type: ignore[method-assign]
    simulation = Simulation(load_model("joint.xml"), stub, StepReference.constant(0.0))
    with pytest.raises(LabError, match="commanded 2 torques for 1 actuated joints"):
        simulation.step()


def test_a_diverging_simulation_writes_no_mujoco_log_file(
    tmp_path: object, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.chdir(tmp_path)  # type: ignore[arg-type]
    # A huge push makes MuJoCo itself warn (bad acceleration) and reset the state.
    with caplog.at_level(logging.DEBUG, logger="lab.mujoco"):
        run = simulate(duration_s=0.1, disturbances=(Push(0.0, 1e15, 0.1),))
    result = run.result
    assert result.diverged, "an acceleration of 1e15 rad/s² should stop the run"
    assert "MuJoCo" in result.divergence.reason, (
        f"MuJoCo should have caught it: {result.divergence}"
    )
    assert any("MuJoCo" in record.getMessage() for record in caplog.records), (
        "MuJoCo's warning should arrive in the lab.mujoco logger"
    )
    files = sorted(p.name for p in tmp_path.iterdir())  # type: ignore[attr-defined]
    assert "MUJOCO_LOG.TXT" not in files, f"no MUJOCO_LOG.TXT should be written, found {files}"


@pytest.mark.parametrize(
    "limits",
    [
        DivergenceLimits(max_abs_qd_rad_s=2.0),
        DivergenceLimits(max_abs_q_rad=0.8),
        DivergenceLimits(max_abs_error_rad=0.7),
    ],
    ids=["speed", "angle", "tracking error"],
)
def test_a_run_stops_at_the_first_period_whose_new_state_check_state_calls_lost(
    limits: DivergenceLimits,
) -> None:
    # The simulation screens each new state itself and calls check_state only when the screen
    # fails: the run must stop exactly where check_state, applied to every period, would.
    def push(o: Observation) -> float:
        return 4.0  # [N·m]: the joint swings up from 0.3 rad, faster and further

    free = simulate(push, duration_s=1.0, initial_q_rad=0.3).result.trace
    first = next(
        k
        for k in range(1, len(free))
        if check_state(
            free.t_s[k],
            free.t_s[k],
            free.q[k].tolist(),
            free.qd[k].tolist(),
            limits,
            free.q[k].tolist(),
            [0.0],
        )
        is not None
    )
    reason = check_state(
        free.t_s[first],
        free.t_s[first],
        free.q[first].tolist(),
        free.qd[first].tolist(),
        limits,
        free.q[first].tolist(),
        [0.0],
    )
    result = simulate(push, duration_s=1.0, initial_q_rad=0.3, limits=limits).result
    assert result.divergence == reason, f"stopped as check_state says at row {first}: {reason}"
    assert len(result.trace) == first, f"after {first} periods, got {len(result.trace)}"


# -- trace and configuration ---------------------------------------------------------------------


def test_trace_csv_has_a_header_with_units_and_one_row_per_sample() -> None:
    pid = Pid(PidGains(kp=20.0, ki=5.0, kd=1.0), H)
    reference = StepReference(np.array([0.0]), np.array([1.0]), 0.01)
    trace = Simulation(load_model("joint.xml"), pid, reference).run(0.05).trace
    rows = list(csv.reader(io.StringIO(trace.to_csv())))
    header, body = rows[0], rows[1:]
    assert header[:8] == [
        "t_s",
        "q_rad",
        "q_measured_rad",
        "q_ref_rad",
        "qd_rad_s",
        "tau_nm",
        "tau_command_nm",
        "tau_external_nm",
    ], f"unexpected header {header}"
    assert set(header[8:]) == {"p_nm", "i_nm", "d_nm"}, "each PID term in N·m"
    assert len(body) == len(trace) == 50, (
        f"one row per sample: {len(body)} rows, {len(trace)} samples"
    )
    table = np.array(body, dtype=float)
    np.testing.assert_allclose(table[:, 0], trace.t_s, rtol=1e-8, err_msg="the t_s column")
    np.testing.assert_allclose(table[:, 1], trace.q[:, 0], rtol=1e-8, err_msg="the q_rad column")
    column = header.index("d_nm")
    np.testing.assert_allclose(table[:, column], trace.terms["d"][:, 0], rtol=1e-8, err_msg="d_nm")


def test_a_recorder_with_max_samples_keeps_only_the_newest_rows() -> None:
    recorder = TraceRecorder(1, max_samples=1500)
    terms = {"p": np.zeros(1)}
    for k in range(3000):
        recorder.append([k * H, *[float(k)] * 7], terms, {})
        if k == 1700:
            terms = {"p": np.zeros(1), "d": np.ones(1)}  # a new controller's terms mid-run
    trace = recorder.trace()
    assert len(recorder) == len(trace) == 1500, f"the newest 1500 rows, got {len(trace)}"
    np.testing.assert_array_equal(trace.q[:, 0], np.arange(1500, 3000))
    np.testing.assert_array_equal(trace.terms["d"][:, 0], (np.arange(1500, 3000) > 1700) * 1.0)


def test_trace_csv_names_each_joint_of_a_two_link_arm() -> None:
    model = load_model("arm2.xml")
    pid = Pid(PidGains(kp=10.0), H, n_joints=2)
    trace = Simulation(model, pid, StepReference.constant(np.zeros(2))).run(0.005).trace
    header = trace.to_csv().splitlines()[0].split(",")
    assert "q_rad[0]" in header and "q_rad[1]" in header, f"per-joint columns expected: {header}"


@pytest.mark.parametrize("rate_hz", [300.0, 2000.0, 0.0, -50.0, math.nan])
def test_a_control_rate_that_is_not_a_whole_number_of_mujoco_steps_raises(rate_hz: float) -> None:
    with pytest.raises(LabError, match=str(rate_hz)):
        Simulation(
            load_model("joint.xml"),
            Stub(),
            StepReference.constant(0.0),
            SimulationConfig(control_rate_hz=rate_hz),
        )


def test_a_control_rate_that_divides_the_physics_rate_sets_the_period() -> None:
    simulation = Simulation(
        load_model("joint.xml"),
        Stub(dt_s=0.004),
        StepReference.constant(0.0),
        SimulationConfig(control_rate_hz=250.0),
    )
    trace = simulation.run(0.04).trace
    np.testing.assert_allclose(
        np.diff(trace.t_s), 0.004, err_msg="250 Hz is 4 MuJoCo steps of 1 ms"
    )
    assert len(trace) == 10, f"0.04 s at 250 Hz is 10 samples, got {len(trace)}"


def test_a_preloaded_lagged_motor_holds_the_arm_from_the_first_instant() -> None:
    from lab.controllers.gravity import GravityModel

    model = load_model("joint.xml")
    q0 = 0.8
    hold = float(GravityModel(model).torque(np.array([q0]))[0])  # m g l sin q0, from MuJoCo

    class Constant:
        dt_s = 0.001

        def reset(self) -> None:
            pass

        def compute(self, observation):
            return Command(tau=np.array([hold]))

    def drop(initial_tau: float | None) -> float:
        simulation = Simulation(
            model,
            Constant(),
            StepReference.constant(q0),
            SimulationConfig(actuator_lag_s=0.05),
            initial_q_rad=q0,
            initial_tau_nm=initial_tau,
        )
        trace = simulation.run(0.3).trace
        return float(np.max(np.abs(trace.q[:, 0] - q0)))

    assert drop(hold) < 1e-6, "a motor already at the holding torque should not let the arm move"
    assert drop(None) > 1e-3, "from zero torque the lag lets the arm drop before it catches up"
