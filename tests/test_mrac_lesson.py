"""The MRAC lesson on the real joint: the truth read from MuJoCo, e → 0 on the steps, gains
approaching k* only under PE, V non-increasing without noise, and noise-driven drift bounded by
σ-modification and projection."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import control
import numpy as np
import pytest

from lab.cli import main
from lab.controllers.mrac import ReferenceModel, matching_gains
from lab.lesson import LessonRun, run_lesson
from lessons.mrac import LESSON, NOISE_DRIFT, Params
from lessons.mrac.model import projection_box
from lessons.mrac.plant import STEP_SEQUENCE, joint_model, true_joint

NO_PAYLOAD = dataclasses.replace(Params(), payload_kg=0.0, log10_gamma=3.0)
NOISY = dataclasses.replace(NO_PAYLOAD, noise_std_rad=0.01, log10_gamma=4.0)
CASES: dict[str, Params] = {
    "default": Params(),
    "fast_payload": dataclasses.replace(Params(), log10_gamma=3.0),
    "steps": NO_PAYLOAD,
    "sines": dataclasses.replace(NO_PAYLOAD, reference="sines", log10_gamma=3.0),
    "ramp": dataclasses.replace(NO_PAYLOAD, reference="ramp", log10_gamma=3.0),
    "noisy": NOISY,
    "noisy_projection": dataclasses.replace(NOISY, projection=True),
    "noisy_sigma": dataclasses.replace(NOISY, sigma_modification=True),
    "default_gamma": dataclasses.replace(NO_PAYLOAD, log10_gamma=2.0),
    "rho_large": dataclasses.replace(
        NO_PAYLOAD, reference="sines", log10_gamma=4.0, omega_m_rad_s=1.0, zeta_m=0.4
    ),
}


@pytest.fixture(scope="module")
def runs() -> dict[str, LessonRun[Params, Any]]:
    model = joint_model()
    return {name: run_lesson(LESSON, params, model=model) for name, params in CASES.items()}


def test_the_true_joint_read_from_mujoco_is_the_one_its_mjcf_states() -> None:
    for payload_kg in (0.0, 0.5, 2.0):
        truth = true_joint(joint_model(), payload_kg)
        # joint.xml: I = 0.01 + 1.0·0.5² kg·m², b = 0.1, m g l = 1.0·9.81·0.5; payload at 0.5 m.
        assert np.isclose(truth.inertia_kg_m2, 0.26 + payload_kg * 0.25, rtol=1e-9)
        assert np.isclose(truth.damping_nm_s_rad, 0.1)
        assert np.isclose(truth.gravity_nm, (1.0 + payload_kg) * 9.81 * 0.5, rtol=1e-9)


def _error(run: LessonRun[Params, Any]) -> tuple[np.ndarray, np.ndarray]:
    trace = run.result.trace
    return trace.t_s, trace.q[:, 0] - trace.signals["q_model"][:, 0]


def test_the_error_goes_to_zero_over_the_step_sequence(runs: dict[str, Any]) -> None:
    t, e = _error(runs["steps"])
    times = [time_s for time_s, _ in STEP_SEQUENCE] + [float(t[-1])]
    peaks = [np.max(np.abs(e[(t >= a) & (t < b)])) for a, b in zip(times, times[1:], strict=False)]
    assert peaks[-1] < 0.25 * peaks[0], (
        f"the last step should be followed far more closely than the first: {peaks} rad"
    )
    tail = np.max(np.abs(e[t >= t[-1] - 1.0]))
    assert tail < 1e-3, f"|e| over the last second should be below 1 mrad, was {tail:.2e} rad"
    assert tail < 0.05 * peaks[0], "and a small fraction (5 %) of the first step's error"


def test_the_gains_approach_their_matching_values_under_pe_and_not_on_the_ramp(
    runs: dict[str, Any],
) -> None:
    sines, ramp = runs["sines"].metrics, runs["ramp"].metrics
    assert sines.gain_error_ratio < 0.75, f"sines: ‖k̂ − k*‖ fell only to {sines.gain_error_ratio}"
    assert ramp.gain_error_ratio > 0.85, f"ramp: ‖k̂ − k*‖ fell to {ramp.gain_error_ratio}"
    assert ramp.rms_error_rad < 1e-3, "on the ramp the error still goes (nearly) to zero"
    # k* in the estimates is the true plant's, recomputed here independently.
    truth = matching_gains(true_joint(joint_model()), ReferenceModel(3.0, 1.0))
    assert np.allclose([estimate.true for estimate in sines.estimates], truth)


def _lyapunov(run: LessonRun[Params, Any]) -> np.ndarray:
    """V from the trace, with P from python-control (independent of the lesson's own V)."""
    params, trace = run.params, run.result.trace
    model = ReferenceModel(params.omega_m_rad_s, params.zeta_m)
    P = control.lyap(model.A.T, np.eye(2))
    e = np.stack(
        [
            trace.q[:, 0] - trace.signals["q_model"][:, 0],
            trace.qd[:, 0] - trace.signals["qd_model"][:, 0],
        ],
        axis=1,
    )
    truth = true_joint(joint_model())
    mismatch = trace.signals["gains"] - matching_gains(truth, model)
    return np.asarray(
        np.einsum("ni,ij,nj->n", e, P, e)
        + np.sum(mismatch**2, axis=1) / (truth.inertia_kg_m2 * params.gamma)
    )


@pytest.mark.parametrize("name", ["steps", "sines", "ramp", "default_gamma"])
def test_v_never_rises_by_more_than_a_thousandth_of_its_start_without_noise(
    runs: dict[str, Any], name: str
) -> None:
    run = runs[name]
    V = _lyapunov(run)
    rise = float(np.max(V - np.minimum.accumulate(V)) / V[0])
    assert rise < 1e-3, f"{name}: V rose by {rise:.2e} of V(0)"
    assert np.isclose(run.metrics.lyapunov_rise, rise, rtol=1e-6, atol=1e-12), "the report's rise"
    assert run.metrics.discrete_margin < 1.0, f"{name}: ρ = {run.metrics.discrete_margin}"
    assert V[-1] < V[0], "and V fell"


def test_v_rises_when_the_discrete_margin_rho_is_far_above_one(runs: dict[str, Any]) -> None:
    run = runs["rho_large"]
    assert run.metrics.discrete_margin > 100, f"ρ = {run.metrics.discrete_margin}"
    V = _lyapunov(run)
    assert np.max(V) > 100 * V[0], "the Euler step's h² term wins: V grows (the bound is real)"


def test_noise_with_a_large_gamma_drifts_and_sigma_or_projection_bounds_it(
    runs: dict[str, Any],
) -> None:
    drift = {
        name: runs[name].metrics.gain_drift for name in ("noisy", "noisy_projection", "noisy_sigma")
    }
    assert drift["noisy"] > 0.9, f"unprotected gains should drift over the second half: {drift}"
    assert drift["noisy_projection"] < NOISE_DRIFT < drift["noisy"], f"projection: {drift}"
    assert drift["noisy_sigma"] < NOISE_DRIFT < drift["noisy"], f"σ-modification: {drift}"
    lower, upper = projection_box(CASES["noisy_projection"])
    gains = runs["noisy_projection"].result.trace.signals["gains"]
    assert np.all((gains >= lower - 1e-12) & (gains <= upper + 1e-12)), (
        "projection stays in its box"
    )
    passed = {name: runs[name].challenges[1].passed for name in drift}
    assert passed == {"noisy": False, "noisy_projection": True, "noisy_sigma": True}, passed
    # σ-modification pays with a bias: its gains end further from k* than they started.
    assert runs["noisy_sigma"].metrics.gain_error_ratio > 1.0


def test_the_payload_challenge_passes_with_a_faster_gamma_and_fails_at_the_default(
    runs: dict[str, Any],
) -> None:
    fast, default = runs["fast_payload"], runs["default"]
    assert {c.name: c.passed for c in fast.challenges}["payload_tracked"], fast.metrics
    assert not {c.name: c.passed for c in default.challenges}["payload_tracked"]
    truth = matching_gains(true_joint(joint_model(), 0.5), ReferenceModel(3.0, 1.0))
    assert np.allclose([e.true for e in fast.metrics.estimates], truth), "k* after the pick-up"
    assert {c.name: c.passed for c in runs["sines"].challenges}["gains_learned"]


def test_run_json_has_the_issues_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "mrac", "--json", "--set", "reference=ramp"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("rms_error_rad", "max_error_rad", "estimates", "challenges", "diverged"):
        assert key in summary, f"missing {key}"
    assert [e["name"] for e in summary["estimates"]] == ["k_q", "k_qd", "k_r", "k_g"]
    assert set(summary["estimates"][0]) == {"name", "estimate", "true", "error_pct"}
    assert len(summary["challenges"]) >= 2 and summary["diverged"] is False


def test_a_bad_value_exits_2_with_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "mrac", "--set", "log10_gamma=9"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "log10_gamma" in lines[0], lines


def test_a_live_gamma_change_keeps_what_was_learned_and_a_new_guess_starts_over() -> None:
    from lab.controllers.mrac import Mrac

    params = CASES["fast_payload"]
    simulation = LESSON.build_simulation(joint_model(), params)
    simulation.run(2.0)
    learned = simulation.controller
    assert isinstance(learned, Mrac)
    gains, state = list(learned.gains), (learned.q_model, learned.qd_model)
    LESSON.apply_params(simulation, dataclasses.replace(params, log10_gamma=2.5))
    kept = simulation.controller
    assert isinstance(kept, Mrac) and kept is not learned and kept.gamma == pytest.approx(10**2.5)
    assert kept.gains == gains and (kept.q_model, kept.qd_model) == state
    LESSON.apply_params(simulation, dataclasses.replace(params, inertia_guess_kg_m2=0.3))
    restarted = simulation.controller
    assert isinstance(restarted, Mrac) and restarted.gains == restarted.initial_gains.tolist()
    assert (restarted.q_model, restarted.qd_model) == state, "the model's state carries over"
    assert simulation.time_s == pytest.approx(2.0), "a live change does not restart the run"


def test_the_references_run_on_for_a_live_session() -> None:
    from lessons.mrac.plant import STEP_PERIOD_S, Ramp, StepSequence

    steps, ramp = StepSequence(), Ramp()
    for t in (0.0, 3.0, 7.0, 12.0, 17.0):
        assert steps.position_rad(t + STEP_PERIOD_S) == steps.position_rad(t)
    t = np.linspace(0.0, 80.0, 8001)
    r = np.array([ramp.position_rad(time_s)[0] for time_s in t])
    assert np.max(np.abs(np.diff(r))) <= ramp.rate_rad_s * 0.01 + 1e-12, "continuous"
    assert r.min() >= 0.0 and r.max() == pytest.approx(ramp.rate_rad_s * ramp.half_period_s)


def test_a_diverged_run_is_reported_with_null_metrics_and_still_draws(
    runs: dict[str, Any],
) -> None:
    from lab.lesson import ChallengeResult
    from lab.plots import new_figure
    from lab.sim.divergence import Divergence
    from lab.sim.simulation import SimulationResult
    from lessons.mrac.metrics import measure

    params = CASES["steps"]
    result = SimulationResult(runs["steps"].result.trace, Divergence(3.0, "the joint spun off"))
    metrics = measure(params, result)
    challenges = tuple(ChallengeResult(c.name, c.title, c.spec, False) for c in LESSON.challenges)
    run = LessonRun(params, result, metrics, challenges)
    summary = json.loads(json.dumps(run.as_json(), allow_nan=False))
    assert summary["diverged"] is True and summary["rms_error_rad"] is None
    assert [e["estimate"] for e in summary["estimates"]] == [None] * 4
    truth = matching_gains(true_joint(joint_model()), ReferenceModel(3.0, 1.0))
    assert np.allclose([e["true"] for e in summary["estimates"]], truth), "the truth is known"
    LESSON.draw_report(new_figure(), run)


def test_the_report_draws_each_gain_ending_at_its_estimate_beside_its_true_value(
    runs: dict[str, Any],
) -> None:
    from lab.plots import new_figure
    from lab.plots.render import figure_state
    from lessons.mrac.report import STATE_KEY

    run, figure = runs["fast_payload"], new_figure()
    LESSON.draw_report(figure, run)
    report = figure_state(figure)[STATE_KEY]
    for line, true_line, estimate in zip(
        report.gains, report.matching, run.metrics.estimates, strict=True
    ):
        assert line.get_ydata()[-1] == pytest.approx(estimate.estimate), estimate.name
        assert true_line.get_ydata()[-1] == pytest.approx(estimate.true), estimate.name
    assert list(report.payload.get_xdata()) == [12.0, 12.0], "the pick-up is marked on V(t)"
    LESSON.draw_report(figure, runs["ramp"])  # the same figure again: updated in place
    assert figure_state(figure)[STATE_KEY] is report and len(report.payload.get_xdata()) == 0
