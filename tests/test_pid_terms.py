"""The PID-terms lesson's claims, checked on the real simulation of assets/joint.xml.

I q̈ + b q̇ + m g l sin q = τ, with m g l = 4.905 N·m; q = 0 hangs down. Each expectation is
computed independently here: steady states by root finding, the PD torque by MuJoCo's own
``<position kp kv>`` actuator.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from typing import Any

import mujoco
import numpy as np
import pytest
from scipy.optimize import brentq

from lab.controllers import Command, Observation, Pid, PidGains, PidOptions
from lab.lesson import LessonRun, run_lesson, sweep
from lab.sim import Divergence, Simulation, SimulationConfig, StepReference, asset_path, load_model
from lessons.pid_terms import LESSON, STEP_TIME_S, Params

MGL = 1.0 * 9.81 * 0.5  # m g l of the link [N·m]
G, TIP_M = 9.81, 0.5  # gravity [m/s²]; hinge to payload [m]
H = 0.001  # control period [s]


def run(duration_s: float = 3.0, **changes: Any) -> LessonRun[Params, Any]:
    """The lesson from its defaults with some parameters changed."""
    return run_lesson(LESSON, dataclasses.replace(Params(), **changes), duration_s=duration_s)


def p_only_error(kp: float, target_rad: float, mgl: float) -> float:
    """The error e = r − q that solves kp·e = mgl·sin(r − e): where P balances gravity."""
    return brentq(lambda e: kp * e - mgl * math.sin(target_rad - e), 0.0, target_rad)


def final_angle(lesson_run: LessonRun[Params, Any], window_s: float = 0.2) -> float:
    """Mean true angle over the last ``window_s`` of the run [rad]."""
    trace = lesson_run.result.trace
    return float(np.mean(trace.q[trace.t_s >= trace.t_s[-1] - window_s, 0]))


def is_monotone(values: list[float], increasing: bool) -> bool:
    pairs = list(zip(values, values[1:], strict=False))
    return all(b > a for a, b in pairs) if increasing else all(b < a for a, b in pairs)


# -- steady state --------------------------------------------------------------------------------


def test_p_control_sags_by_the_error_where_kp_e_balances_gravity() -> None:
    kp, target = 20.0, 1.0
    lesson_run = run(kp=kp, ki=0.0, kd=3.0, target_rad=target)
    expected = p_only_error(kp, target, MGL)
    measured = lesson_run.metrics.step.steady_state_error
    assert measured == pytest.approx(expected, rel=0.02), (
        f"P control alone holds the joint where Kp·e = m g l sin q: e = {expected:.4f} rad "
        f"for Kp = {kp}; measured {measured:.4f} rad"
    )


def test_adding_ki_removes_the_sag() -> None:
    lesson_run = run(duration_s=4.0, kp=20.0, ki=40.0, kd=3.0)
    error = lesson_run.metrics.step.steady_state_error
    assert abs(error) < 1e-3, f"an integral term should remove the sag: |e| = {abs(error):.2e} rad"


def test_gravity_compensation_removes_the_sag_without_ki() -> None:
    lesson_run = run(kp=20.0, ki=0.0, kd=3.0, gravity_compensation=True)
    error = lesson_run.metrics.step.steady_state_error
    assert abs(error) < 1e-3, (
        f"with g(q) fed forward, P control needs no integral: |e| = {abs(error):.2e} rad"
    )


def test_a_payload_unknown_to_the_gravity_model_brings_the_sag_back() -> None:
    kp, target, payload_kg = 20.0, 1.0, 0.5
    lesson_run = run(
        duration_s=4.0,
        kp=kp,
        kd=3.0,
        target_rad=target,
        gravity_compensation=True,
        payload_kg=payload_kg,
        disturbance_time_s=0.2,
    )
    expected = p_only_error(kp, target, payload_kg * G * TIP_M)
    measured = target - final_angle(lesson_run)
    assert measured == pytest.approx(expected, rel=0.05), (
        f"g(q) does not know the {payload_kg} kg payload, so Kp·e = m_p g l sin q: "
        f"e = {expected:.4f} rad expected, measured {measured:.4f} rad"
    )


# -- gain effects --------------------------------------------------------------------------------


def test_raising_kp_shortens_the_rise_time_and_raises_the_overshoot() -> None:
    gains = [10.0, 20.0, 40.0, 80.0]
    runs = [run(kp=kp, torque_limit_nm=50.0) for kp in gains]
    rise = [r.metrics.step.rise_time_s for r in runs]
    overshoot = [r.metrics.step.overshoot_pct for r in runs]
    shown = ", ".join(
        f"Kp {k:g}: {t * 1000:.0f} ms / {o:.1f} %"
        for k, t, o in zip(gains, rise, overshoot, strict=True)
    )
    assert is_monotone(rise, increasing=False), f"rise time should fall as Kp rises: {shown}"
    assert is_monotone(overshoot, increasing=True), f"overshoot should grow as Kp rises: {shown}"


def test_raising_kd_lowers_the_overshoot() -> None:
    gains = [0.5, 1.0, 2.0, 3.0]
    overshoot = [run(kd=kd).metrics.step.overshoot_pct for kd in gains]
    shown = " → ".join(f"{o:.1f} %" for o in overshoot)
    assert is_monotone(overshoot, increasing=False), (
        f"overshoot should drop as Kd rises over {gains}: {shown}"
    )


def test_anti_windup_lowers_the_overshoot_under_torque_saturation() -> None:
    scenario = dict(kp=20.0, ki=50.0, kd=2.0, torque_limit_nm=5.0, derivative_on_measurement=True)
    wound = run(anti_windup=False, **scenario)
    clamped = run(anti_windup=True, **scenario)
    saturated = np.mean(np.abs(wound.result.trace.tau[:, 0]) >= 5.0 - 1e-9)
    assert saturated > 0.1, f"the motor should saturate for a while, not {saturated:.0%} of the run"
    before, after = wound.metrics.step.overshoot_pct, clamped.metrics.step.overshoot_pct
    assert after < before, f"anti-windup should lower the overshoot: {before:.1f} % → {after:.1f} %"


def test_derivative_on_measurement_removes_the_derivative_kick() -> None:
    kd, target, cutoff_hz = 1.0, 1.0, 100.0

    def kick(on_measurement: bool) -> tuple[float, float]:
        lesson_run = run(
            duration_s=0.3,
            kd=kd,
            target_rad=target,
            derivative_cutoff_hz=cutoff_hz,
            derivative_on_measurement=on_measurement,
        )
        trace = lesson_run.result.trace
        after = (trace.t_s >= STEP_TIME_S - 1e-9) & (trace.t_s < STEP_TIME_S + 0.01)
        d_term = trace.terms["d"][after, 0]
        return float(np.max(np.abs(d_term))), float(d_term[0])

    (on_error, first), (on_measurement, _) = kick(False), kick(True)
    alpha = H / (H + 1.0 / (2.0 * math.pi * cutoff_hz))
    assert first == pytest.approx(kd * target / H * alpha, rel=1e-9), (
        f"the kick on error is Kd·Δr/h·α = {kd * target / H * alpha:.1f} N·m, got {first:.1f} N·m"
    )
    assert on_measurement * 10 < on_error, (
        f"differentiating −q instead of e should shrink the D peak after the step by > 10×: "
        f"{on_error:.1f} N·m → {on_measurement:.2f} N·m"
    )


# -- equivalence with MuJoCo's position servo ----------------------------------------------------


def position_servo_model(kp: float, kv: float) -> mujoco.MjModel:
    """joint.xml with its torque motor replaced by MuJoCo's PD servo τ = kp(ctrl − q) − kv q̇."""
    xml = asset_path("joint.xml").read_text()
    servo = f'<position name="servo" joint="hinge" kp="{kp!r}" kv="{kv!r}" ctrlrange="-100 100"/>'
    replaced, count = re.subn(r"<motor\b[^>]*/>", servo, xml)
    assert count == 1, "joint.xml should have exactly one <motor>"
    return mujoco.MjModel.from_xml_string(replaced)


class Recording:
    """Delegates to a controller and keeps every observation it was given."""

    def __init__(self, controller: Pid) -> None:
        self.controller = controller
        self.dt_s = controller.dt_s
        self.seen: list[Observation] = []

    def reset(self) -> None:
        self.controller.reset()
        self.seen.clear()

    def compute(self, observation: Observation) -> Command:
        self.seen.append(observation)
        return self.controller.compute(observation)


def unfiltered_pd_run(kp: float, kd: float) -> tuple[Any, Recording]:
    options = PidOptions(derivative_cutoff_hz=None, derivative_on_measurement=True)
    controller = Recording(Pid(PidGains(kp, 0.0, kd), H, options))
    reference = StepReference(np.array([0.0]), np.array([1.2]), 0.05)
    simulation = Simulation(load_model("joint.xml"), controller, reference, SimulationConfig())
    trace = simulation.run(1.0).trace
    assert np.max(np.abs(trace.tau_command)) < 50.0, (
        "the torque should stay below the ±50 N·m motor limit"
    )
    return trace, controller


def servo_forces(
    kp: float, kd: float, q: np.ndarray, qd: np.ndarray, ctrl: np.ndarray
) -> np.ndarray:
    model = position_servo_model(kp, kd)
    data = mujoco.MjData(model)
    forces = np.empty(len(q))
    for k in range(len(q)):
        data.qpos[0], data.qvel[0], data.ctrl[0] = q[k], qd[k], ctrl[k]
        mujoco.mj_forward(model, data)
        forces[k] = data.actuator_force[0]
    return forces


def test_our_pd_on_the_true_state_matches_mujocos_position_actuator() -> None:
    kp, kd = 30.0, 2.0
    trace, _ = unfiltered_pd_run(kp, kd)
    # implicitfast integrates q with the new velocity, so (q_k − q_{k−1})/h equals q̇_k.
    expected = servo_forces(kp, kd, trace.q[:, 0], trace.qd[:, 0], trace.q_ref[:, 0])
    np.testing.assert_allclose(
        trace.tau[:, 0],
        expected,
        rtol=1e-9,
        atol=1e-9 * np.max(np.abs(expected)),
        err_msg=f"our PD (Kp = {kp}, Kd = {kd}, D on measurement, no filter) should give "
        f"MuJoCo's <position kp kv> force at every sample's (q, q̇, q_ref)",
    )


def test_our_pd_on_what_it_measured_matches_mujocos_position_actuator() -> None:
    kp, kd = 30.0, 2.0
    trace, recording = unfiltered_pd_run(kp, kd)
    q = np.array([o.q[0] for o in recording.seen])
    qd = np.array([o.qd[0] for o in recording.seen])
    expected = servo_forces(kp, kd, q, qd, trace.q_ref[:, 0])
    np.testing.assert_allclose(
        trace.tau[:, 0],
        expected,
        rtol=1e-9,
        atol=1e-9 * np.max(np.abs(expected)),
        err_msg=f"our PD (Kp = {kp}, Kd = {kd}, D on measurement, no filter) should give "
        f"MuJoCo's <position kp kv> force at the (q, q̇) it was shown",
    )
    assert np.ptp(qd) > 1.0, "the joint should move, or the derivative part is untested"


# -- challenges ----------------------------------------------------------------------------------

#: For each challenge, parameters found by a small offline search (kp × kd × ki × switches).
PASSING = {
    "fast_and_gentle": dict(
        kp=60.0, kd=6.0, gravity_compensation=True, derivative_on_measurement=True
    ),
    "no_sag": dict(kp=30.0, kd=4.0, ki=50.0, anti_windup=True, derivative_on_measurement=True),
    "quiet_damping": dict(
        kp=10.0,
        kd=3.0,
        derivative_cutoff_hz=10.0,
        noise_std_rad=0.003,
        gravity_compensation=True,
        derivative_on_measurement=True,
    ),
}


def test_every_challenge_has_a_passing_parameter_set_listed_here() -> None:
    names = {challenge.name for challenge in LESSON.challenges}
    assert names == set(PASSING), f"the lesson's challenges {names} should each be tested here"


@pytest.mark.parametrize("name", sorted(PASSING))
def test_a_good_parameter_set_passes_the_challenge(name: str) -> None:
    lesson_run = run(**PASSING[name])
    outcome = {c.name: c.passed for c in lesson_run.challenges}
    assert outcome[name], f"{name} should pass with {PASSING[name]}: metrics {lesson_run.metrics}"


@pytest.mark.parametrize("name", sorted(PASSING))
def test_the_default_parameters_fail_the_challenge(name: str) -> None:
    outcome = {c.name: c.passed for c in run().challenges}
    assert not outcome[name], f"{name} should not be solved by the defaults"


# -- sweeps and wild parameters -------------------------------------------------------------------


def test_a_sweep_of_kp_returns_one_run_per_value_with_falling_rise_times() -> None:
    values = [10.0, 20.0, 40.0, 80.0]
    result = sweep(LESSON, dataclasses.replace(Params(), torque_limit_nm=50.0), "kp", values)
    assert len(result.runs) == 4, (
        f"a sweep over 4 values should run 4 times, ran {len(result.runs)}"
    )
    assert [r.params.kp for r in result.runs] == values, "each run uses its value of Kp"
    rise = result.metric("rise_time_s")
    assert is_monotone(rise, increasing=False), (
        f"rise time should fall as Kp rises over {values}: "
        + " → ".join(f"{t * 1000:.0f} ms" for t in rise)
    )


@pytest.mark.parametrize(
    "changes",
    [
        dict(kp=200.0, kd=0.0, noise_std_rad=0.05),
        dict(kp=200.0, ki=400.0, kd=0.0, torque_limit_nm=50.0, noise_std_rad=0.05),
        dict(
            kp=200.0, kd=10.0, derivative_cutoff_hz=500.0, torque_limit_nm=50.0, noise_std_rad=0.05
        ),
        dict(kp=0.0, ki=400.0, kd=0.0, torque_limit_nm=0.5, target_rad=-2.5, push_torque_nm=20.0),
    ],
)
def test_wild_parameters_within_range_finish_or_diverge_with_a_typed_outcome(
    changes: dict[str, Any],
) -> None:
    lesson_run = run(duration_s=2.0, **changes)
    divergence = lesson_run.result.divergence
    if divergence is None:
        assert np.all(np.isfinite(lesson_run.result.trace.q)), f"{changes}: finite if it finished"
    else:
        assert isinstance(divergence, Divergence) and divergence.reason, "a typed, explained stop"
        assert not any(c.passed for c in lesson_run.challenges), "a diverged run passes nothing"
    json.dumps(lesson_run.as_json(), allow_nan=False)


def _linearized_closed_loop_is_stable(kp: float, ki: float, kd: float, q0_rad: float) -> bool:
    """python-control on the joint linearized at q0: I s^3 + (b + kd) s^2 + (kp + mgl cos q0) s + ki."""
    import control

    inertia, damping, mgl = 0.26, 0.1, 4.905
    plant = control.tf([1.0], [inertia, damping, mgl * math.cos(q0_rad)])
    pid = control.tf([kd, kp, ki], [1.0, 0.0])
    closed = control.feedback(pid * plant, 1)
    return bool(np.all(np.real(control.poles(closed)) < 0))


@pytest.mark.parametrize(
    ("kp", "ki", "kd"), [(20.0, 400.0, 1.0), (5.0, 100.0, 0.0), (20.0, 200.0, 1.0)]
)
def test_gains_the_linear_model_calls_unstable_make_the_live_loop_lose_control(kp, ki, kd) -> None:
    assert not _linearized_closed_loop_is_stable(kp, ki, kd, q0_rad=1.0)
    params = dataclasses.replace(Params(), kp=kp, ki=ki, kd=kd)
    run = run_lesson(LESSON, params, duration_s=10.0)
    assert run.diverged, (
        f"Kp={kp}, Ki={ki}, Kd={kd} is unstable on the linear model; the sim should lose control"
    )
    assert "unstable" in run.result.divergence.reason
    assert run.as_json()["diverged"] is True
    assert not any(run.as_json()["challenges"].values()), "a diverged run passes no challenge"


@pytest.mark.parametrize(("kp", "ki", "kd"), [(40.0, 50.0, 6.0), (20.0, 20.0, 2.0)])
def test_gains_the_linear_model_calls_stable_keep_control(kp, ki, kd) -> None:
    assert _linearized_closed_loop_is_stable(kp, ki, kd, q0_rad=1.0)
    params = dataclasses.replace(Params(), kp=kp, ki=ki, kd=kd, torque_limit_nm=50.0)
    run = run_lesson(LESSON, params, duration_s=10.0)
    assert not run.diverged, (
        f"Kp={kp}, Ki={ki}, Kd={kd} is stable on the linear model: {run.result.divergence}"
    )


def test_under_a_low_torque_limit_more_kp_stops_shortening_the_rise_time() -> None:
    wide = [run(kp=kp, torque_limit_nm=50.0).metrics.step.rise_time_s for kp in (40.0, 80.0)]
    tight = [run(kp=kp, torque_limit_nm=10.0).metrics.step.rise_time_s for kp in (40.0, 80.0)]
    assert wide[1] < 0.85 * wide[0], f"with 50 N·m, Kp 40 → 80 should shorten the rise time: {wide}"
    assert tight[1] > 0.9 * tight[0], (
        f"with 10 N·m the motor saturates; rise time barely changes: {tight}"
    )
    # Independent bound: no controller can rise faster than full torque allows. From rest at 0,
    # the 10 %–90 % rise of a 1 rad step under |τ| ≤ 10 N·m against gravity takes at least the
    # time a bang of +10 N·m needs to cover 0.1 → 0.9 rad (integrated without gravity: a bound).
    inertia, limit = 0.26, 10.0
    fastest = math.sqrt(2 * 0.9 * inertia / limit) - math.sqrt(2 * 0.1 * inertia / limit)
    assert tight[1] >= fastest, (
        f"rise time {tight[1]:.3f} s beats the bang-bang bound {fastest:.3f} s"
    )


def test_the_derivative_filter_is_what_quiets_the_d_term_under_noise() -> None:
    noisy = dict(
        kp=10.0,
        kd=3.0,
        noise_std_rad=0.003,
        gravity_compensation=True,
        derivative_on_measurement=True,
    )
    rms = {
        hz: run(derivative_cutoff_hz=hz, **noisy).metrics.derivative_rms_nm
        for hz in (10.0, 100.0, 500.0)
    }
    assert rms[10.0] < rms[100.0] < rms[500.0], f"a lower cutoff should pass less noise: {rms}"
    # Closed form: the unfiltered backward difference of white noise σ has RMS σ·√2/h, so the
    # raw D term's noise is Kd·σ·√2/h; any filter can only lower it.
    bound = 3.0 * 0.003 * math.sqrt(2) / 0.001
    assert rms[500.0] < bound and rms[10.0] < 0.1 * bound
    passed = run(derivative_cutoff_hz=10.0, **noisy).challenges
    failed = run(derivative_cutoff_hz=100.0, **noisy).challenges
    assert next(c for c in passed if c.name == "quiet_damping").passed
    assert not next(c for c in failed if c.name == "quiet_damping").passed, (
        "without the filter the challenge must fail"
    )


# -- settled: a steady-state error read from a run still ringing says so (issue #12) ----------


def gravity_torque_nm(q_rad: float) -> float:
    """MuJoCo's own gravity torque on the joint held still at ``q_rad`` (qfrc_bias at q̇ = 0)."""
    model = load_model("joint.xml")
    data = mujoco.MjData(model)
    data.qpos[0] = q_rad
    mujoco.mj_forward(model, data)
    return float(data.qfrc_bias[0])


def test_kp_80_kd_1_over_the_default_run_is_flagged_not_settled_in_the_metrics_and_json() -> None:
    lesson_run = run(kp=80.0, kd=1.0)
    sag = p_only_error(80.0, 1.0, MGL)
    measured = lesson_run.metrics.step.steady_state_error
    assert abs(measured / sag - 1) > 0.01, (
        f"the case of issue #12: still ringing at 3 s, its error {measured:.5f} rad is off the "
        f"P-only sag {sag:.5f} rad"
    )
    assert lesson_run.metrics.step.settled is False, "a run that still rings is not settled"
    assert lesson_run.as_json()["settled"] is False, "--json says so too"


@pytest.mark.parametrize(("kd", "duration_s"), [(1.0, 10.0), (6.0, 3.0)])
def test_kp_80_settled_by_a_long_run_or_more_kd_reads_the_gravity_torque_over_kp(
    kd: float, duration_s: float
) -> None:
    kp = 80.0
    lesson_run = run(duration_s=duration_s, kp=kp, kd=kd)
    step = lesson_run.metrics.step
    assert step.settled and lesson_run.as_json()["settled"] is True, (
        f"Kd = {kd} over {duration_s} s ends at rest: settled"
    )
    sag = gravity_torque_nm(step.final_value) / kp
    assert step.steady_state_error == pytest.approx(sag, rel=1e-6), (
        f"settled, P-only control holds where Kp·e = g(q): e = {sag:.7f} rad (MuJoCo's gravity "
        f"torque at the final angle over Kp); measured {step.steady_state_error:.7f} rad"
    )
    assert step.steady_state_error == pytest.approx(p_only_error(kp, 1.0, MGL), rel=1e-6), (
        "and it is the root of Kp·e = m g l sin(r − e)"
    )


def test_the_default_parameters_end_settled() -> None:
    lesson_run = run()
    assert lesson_run.metrics.step.settled, "the defaults ring down inside the 3 s run: settled"


def report_texts(lesson_run: LessonRun[Params, Any]) -> str:
    """Every text the report figure shows, joined."""
    from matplotlib.text import Text

    from lab.plots.render import new_figure

    figure = new_figure()
    LESSON.draw_report(figure, lesson_run)
    return "\n".join(text.get_text() for text in figure.findobj(Text))


def test_the_report_of_an_unsettled_run_says_not_settled_and_settling_not_reached() -> None:
    texts = report_texts(run(kp=80.0, kd=1.0))
    error_line = next(line for line in texts.splitlines() if line.startswith("ss error"))
    assert "not settled" in error_line, f"the error is marked: {error_line!r}"
    settling_line = next(line for line in texts.splitlines() if line.startswith("settling"))
    assert "not reached" in settling_line, f"no final settling time: {settling_line!r}"


def test_the_report_of_a_settled_run_does_not_say_not_settled() -> None:
    texts = report_texts(run(kp=80.0, kd=6.0))
    assert "not settled" not in texts and "not reached" not in texts, texts
