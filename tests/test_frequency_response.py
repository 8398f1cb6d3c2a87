"""The loop model's frequency response, margins and bandwidth, against python-control on the
same loop (built here independently, factor by factor) and against sine tests on the sim."""

from __future__ import annotations

import math
import warnings
from typing import Any

import control
import numpy as np
import pytest

from lab.analysis.chirp_experiment import ExcitedController
from lab.analysis.frequency_response import (
    JointModel,
    LoopModel,
    PidModel,
    joint_model,
    loop_margins,
)
from lab.controllers.gravity import OperatingPointPid
from lab.controllers.pid import Pid, PidGains, PidOptions
from lab.errors import LabError
from lab.linearization import linearize
from lab.tuning import JointPlant

H = 0.001  # control period [s]
PLANT = JointPlant(0.5, actuator_lag_s=0.01, measurement_delay_s=0.005)
GAINS = PidGains(40.0, 20.0, 2.0)
CUTOFF_HZ = 50.0

LOOPS = {
    "defaults": (PLANT, GAINS, CUTOFF_HZ),
    "stiff and fast": (PLANT, PidGains(60.0, 50.0, 8.0), 50.0),
    "horizontal, long delay": (JointPlant(1.5, 0.02, 0.012), PidGains(10.0, 5.0, 1.0), 20.0),
    "no integral, no filter": (JointPlant(0.3, 0.005, 0.003), PidGains(30.0, 0.0, 1.5), None),
}


def python_control_factors(
    plant: JointPlant, gains: PidGains, cutoff_hz: float | None
) -> list[Any]:
    """C(z), the motor lag, the joint and z^{-d} of the sim's loop, from the PID law, the sim's
    lag and MuJoCo's linearization."""
    z = control.tf([1, 0], [1], H)
    alpha = 1.0 if cutoff_hz is None else H / (H + 1 / (2 * math.pi * cutoff_hz))
    pid = gains.kd * alpha * (z - 1) / (H * (z - (1 - alpha))) + gains.kp
    if gains.ki:
        pid = pid + gains.ki * H * z / (z - 1)
    lag = 1 - math.exp(-H / plant.actuator_lag_s)
    motor = lag * z / (z - (1 - lag))
    joint = control.ss2tf(linearize(plant.load_model(), plant.operating_angle_rad).discrete(H))
    delay = control.tf([1], [1] + [0] * round(plant.measurement_delay_s / H), H)
    return [pid, motor, joint, delay]


def python_control_loop(plant: JointPlant, gains: PidGains, cutoff_hz: float | None) -> Any:
    """L(z) = their product."""
    pid, motor, joint, delay = python_control_factors(plant, gains, cutoff_hz)
    return pid * motor * joint * delay


def lab_loop(plant: JointPlant, gains: PidGains, cutoff_hz: float | None) -> LoopModel:
    return LoopModel(joint_model(plant, H), PidModel(gains, cutoff_hz, H))


@pytest.mark.parametrize("name", sorted(LOOPS))
def test_margins_and_crossovers_equal_python_controls_stability_margins(name: str) -> None:
    loop = LOOPS[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control falls back to its frd method here
        gm, pm, sm, w_pc, w_gc, _ = control.stability_margins(python_control_loop(*loop))
    margins = loop_margins(lab_loop(*loop))
    ours = (margins.gain_margin_ratio, margins.phase_margin_deg, margins.phase_crossover_rad_s)
    assert ours == pytest.approx((gm, pm, w_pc), rel=1e-4), (
        f"{name}: GM, PM, ω_pc = {ours} should equal python-control's {(gm, pm, w_pc)}"
    )
    assert margins.gain_crossover_rad_s == pytest.approx(w_gc, rel=1e-4), "ω_gc"
    assert margins.stability_margin == pytest.approx(sm, rel=1e-3), "min |1 + L|"
    assert margins.gain_margin_db == pytest.approx(20 * math.log10(gm), rel=1e-4), "GM in dB"
    assert margins.phase_crossover_hz == pytest.approx(w_pc / (2 * math.pi), rel=1e-4)
    assert margins.gain_crossover_hz == pytest.approx(w_gc / (2 * math.pi), rel=1e-4)


def test_the_frequency_response_equals_python_controls_on_the_unit_circle() -> None:
    omega = np.geomspace(0.1, 3000.0, 50)
    z = np.exp(1j * omega * H)
    # factor by factor: the product's high-order polynomials lose digits near z = 1
    expected = np.prod([factor(z) for factor in python_control_factors(*LOOPS["defaults"])], axis=0)
    ours = lab_loop(*LOOPS["defaults"]).open_loop(omega)
    error = np.max(np.abs(ours - expected) / np.abs(expected))
    assert error < 1e-8, (
        f"L(e^{{jωh}}) should be python-control's; worst relative error {error:.1e}"
    )


@pytest.mark.parametrize("name", sorted(LOOPS))
def test_stability_agrees_with_the_closed_loop_poles_of_python_control(name: str) -> None:
    closed = control.feedback(python_control_loop(*LOOPS[name]), 1)
    expected = bool(np.all(np.abs(closed.poles()) < 1))
    assert loop_margins(lab_loop(*LOOPS[name])).stable is expected, f"{name}: stable?"


def test_a_loop_past_its_gain_margin_is_unstable_and_below_it_stable() -> None:
    margins = loop_margins(lab_loop(*LOOPS["defaults"]))
    for factor, stable in ((0.9, True), (1.1, False)):
        scale = factor * margins.gain_margin_ratio
        gains = PidGains(GAINS.kp * scale, GAINS.ki * scale, GAINS.kd * scale)
        assert loop_margins(lab_loop(PLANT, gains, CUTOFF_HZ)).stable is stable, (
            f"the loop with every gain × {factor:g} GM should be {'stable' if stable else 'unstable'}"
        )


def test_the_sampled_bandwidth_is_where_t_first_falls_3_db_below_its_dc_value() -> None:
    margins = loop_margins(lab_loop(*LOOPS["defaults"]))
    closed = control.feedback(python_control_loop(*LOOPS["defaults"]), 1)
    dc = abs(closed(1.0))
    level = dc * 10 ** (-3 / 20)
    at = abs(closed(np.exp(1j * margins.bandwidth_rad_s * H)))
    below = np.geomspace(1e-2, margins.bandwidth_rad_s * 0.999, 500)
    assert at == pytest.approx(level, rel=1e-6), "|T| at the bandwidth should be DC − 3 dB"
    assert np.all(np.abs(closed(np.exp(1j * below * H))) > level), "and above it below"
    assert margins.bandwidth_hz == pytest.approx(margins.bandwidth_rad_s / (2 * math.pi))


def textbook_pade(plant: JointPlant, gains: PidGains, cutoff_hz: float) -> Any:
    """The continuous loop with a 10th-order Padé delay."""
    s = control.tf("s")
    jm = joint_model(plant, H)
    pid = gains.kp + gains.ki / s + gains.kd * s / (1 + s / (2 * math.pi * cutoff_hz))
    joint = 1 / (jm.inertia_kg_m2 * s**2 + jm.damping_nms_rad * s + jm.stiffness_nm_rad)
    delay = control.tf(*control.pade(plant.measurement_delay_s, 10))
    return pid * joint / (plant.actuator_lag_s * s + 1) * delay


def test_the_textbook_margins_and_bandwidth_equal_python_control_with_a_pade_delay() -> None:
    system = textbook_pade(PLANT, GAINS, CUTOFF_HZ)
    gm, pm, _, w_pc, w_gc, _ = control.stability_margins(system)
    textbook = LoopModel(joint_model(PLANT, H), PidModel(GAINS, CUTOFF_HZ, H), sampled=False)
    margins = loop_margins(textbook)
    ours = (margins.gain_margin_ratio, margins.phase_margin_deg, margins.phase_crossover_rad_s)
    assert ours == pytest.approx((gm, pm, w_pc), rel=1e-4), f"{ours} vs {(gm, pm, w_pc)}"
    assert margins.gain_crossover_rad_s == pytest.approx(w_gc, rel=1e-4)
    bandwidth = control.bandwidth(control.feedback(system, 1))
    assert margins.bandwidth_rad_s == pytest.approx(bandwidth, rel=1e-3), "control.bandwidth"
    assert margins.stable is None, "the textbook loop's stability is not claimed"


# -- the model against sine tests on the real simulation ----------------------------------------


def sine_test(frequency_hz: float, cycles: int = 6) -> complex:
    """L at one frequency from a steady sine added to the torque command on the sim:
    L = −C/U, the first Fourier coefficients of the PID's share c and of the command u."""
    tau0 = PLANT.gravity_torque_nm()
    period_steps = round(1 / (frequency_hz * H))
    settle = max(3.0, 3 / frequency_hz)
    total = settle + cycles * period_steps * H
    t = np.arange(round(total / H)) * H
    samples = 0.1 * np.sin(2 * math.pi * frequency_hz * t)
    pid = OperatingPointPid(Pid(GAINS, H, PidOptions(derivative_cutoff_hz=CUTOFF_HZ)), tau0)
    simulation = PLANT.simulation(ExcitedController(pid, samples))
    simulation.initial_tau_nm = np.array([tau0])
    simulation.reset()
    trace = simulation.run(total).trace
    last = slice(len(trace.t_s) - cycles * period_steps, len(trace.t_s))
    phasor = np.exp(-2j * math.pi * frequency_hz * trace.t_s[last])
    d = trace.terms["excitation"][last, 0]
    u = trace.tau_command[last, 0] - tau0
    return complex(-np.sum((u - d) * phasor) / np.sum(u * phasor))


@pytest.fixture(scope="module")
def sine_tests() -> dict[float, complex]:
    return {f: sine_test(f) for f in (1.0, 10.0, 100.0)}


def test_the_sampled_model_matches_sine_tests_on_the_sim_to_a_hundredth_of_a_db(
    sine_tests: dict[float, complex],
) -> None:
    loop = lab_loop(*LOOPS["defaults"])
    for f, measured in sine_tests.items():
        ratio = loop.open_loop(np.array([2 * math.pi * f]))[0] / measured
        gain_db, phase_deg = 20 * math.log10(abs(ratio)), math.degrees(np.angle(ratio))
        assert abs(gain_db) < 0.01 and abs(phase_deg) < 0.05, (
            f"at {f:g} Hz the model is {gain_db:+.3f} dB, {phase_deg:+.3f}° off the sim"
        )


def test_the_sim_shows_no_half_period_hold_delay_and_the_textbook_loop_drifts_at_100_hz(
    sine_tests: dict[float, complex],
) -> None:
    omega = 2 * math.pi * 100.0
    loop = lab_loop(*LOOPS["defaults"])
    with_hold = loop.open_loop(np.array([omega]))[0] * np.exp(-1j * omega * H / 2)
    off = math.degrees(np.angle(with_hold / sine_tests[100.0]))
    assert off == pytest.approx(-math.degrees(omega * H / 2), abs=0.1), (
        f"an extra ωh/2 hold delay would put the model {off:.1f}° off the sim at 100 Hz"
    )
    textbook = LoopModel(loop.plant, loop.controller, sampled=False)
    for f, (low, high) in {1.0: (0, 0.3), 10.0: (0, 0.3), 100.0: (10, 20)}.items():
        w = np.array([2 * math.pi * f])
        drift = abs(math.degrees(np.angle(textbook.open_loop(w)[0] / loop.open_loop(w)[0])))
        assert low <= drift <= high, f"textbook vs sampled at {f:g} Hz: {drift:.2f}°"


def test_the_joint_model_is_read_from_mujoco_and_rounds_the_delay_to_periods() -> None:
    jm = joint_model(JointPlant(0.5, 0.01, 0.0054), H)
    assert isinstance(jm, JointModel)
    assert jm.inertia_kg_m2 == pytest.approx(0.26) and jm.damping_nms_rad == pytest.approx(0.1)
    assert jm.stiffness_nm_rad == pytest.approx(4.905 * math.cos(0.5), rel=1e-6)
    assert jm.delay_periods == 5 and jm.delay_s == pytest.approx(0.005)


def test_a_non_positive_control_period_is_a_lab_error_naming_it() -> None:
    with pytest.raises(LabError, match="dt_s must be > 0 s, got 0.0"):
        PidModel(GAINS, CUTOFF_HZ, 0.0)


@pytest.mark.parametrize(
    ("name", "slower"),
    [
        ("measurement delay +5 ms", JointPlant(0.5, 0.01, 0.010)),
        ("actuator lag ×3", JointPlant(0.5, 0.03, 0.005)),
    ],
)
def test_more_delay_or_lag_costs_phase_and_a_delay_exactly_omega_times_it(
    name: str, slower: JointPlant
) -> None:
    omega = np.geomspace(1.0, 600.0, 200)
    before = lab_loop(PLANT, GAINS, CUTOFF_HZ).open_loop(omega)
    after = lab_loop(slower, GAINS, CUTOFF_HZ).open_loop(omega)
    loss = np.angle(after / before)
    assert np.all(loss < 0), f"{name} should lower the phase at every frequency"
    if slower.measurement_delay_s != PLANT.measurement_delay_s:
        extra = slower.measurement_delay_s - PLANT.measurement_delay_s
        assert np.allclose(loss, -omega * extra, atol=1e-9), "a delay costs exactly ω·Δθ"


def test_a_lower_derivative_filter_cutoff_costs_phase_from_below_the_crossover_up() -> None:
    # (far below the crossover the filter's extra real part even adds a few hundredths of a
    # degree where the integral dominates: the loss starts near ω_i = ki/kp)
    omega = np.geomspace(5.0, 2000.0, 200)
    sharp = lab_loop(PLANT, GAINS, 100.0).open_loop(omega)
    smooth = lab_loop(PLANT, GAINS, 10.0).open_loop(omega)
    assert np.all(np.angle(smooth / sharp) < 0), "a lower cutoff lags the D term more"
    assert (
        loop_margins(lab_loop(PLANT, GAINS, 10.0)).phase_margin_deg
        < loop_margins(lab_loop(PLANT, GAINS, 100.0)).phase_margin_deg
    )
