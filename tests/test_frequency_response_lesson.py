"""The frequency-response lesson: its JSON, its challenge against an independent check
(python-control on the same loop, the sim's own step), its report, its chirp experiment."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import textwrap
import warnings
from typing import Any

import control
import numpy as np
import pytest
from test_frequency_response import python_control_loop

from lab.errors import LabError
from lab.lesson import LessonRun, run_lesson
from lab.plots import figure_to_rgb, new_figure, save_figure
from lessons.frequency_response import LESSON, apply_params, build_simulation
from lessons.frequency_response.experiments import EXPERIMENTS
from lessons.frequency_response.model import (
    BANDWIDTH_GOAL_HZ,
    GM_GOAL_DB,
    OVERSHOOT_AGREEMENT_PCT,
    PM_GOAL_DEG,
    REPORT_FREQUENCIES_HZ,
    STEP_TIME_S,
    Params,
    plant_of,
)

H = 0.001
#: A short chirp for the tests: resolved from about 0.5 Hz.
SHORT_CHIRP = {"chirp_duration_s": 30.0, "chirp_start_hz": 0.5}
PASSING = Params(kp=60.0, ki=50.0, kd=8.0)
MARGIN_KEYS = {
    "phase_margin_deg",
    "gain_margin_db",
    "gain_margin_ratio",
    "gain_crossover_hz",
    "gain_crossover_rad_s",
    "phase_crossover_hz",
    "phase_crossover_rad_s",
    "bandwidth_hz",
    "bandwidth_rad_s",
    "closed_loop_stable",
}
POINT_KEYS = {
    "frequency_hz",
    "gain_db",
    "phase_deg",
    "coherence",
    "good",
    "model_gain_db",
    "model_phase_deg",
}


def headless_params(**changes: Any) -> Params:
    """The parameters ``robot-lab run`` uses: the headless defaults, then ``changes``."""
    return dataclasses.replace(Params(), **{**dict(LESSON.headless_defaults), **changes})


@pytest.fixture(scope="module")
def headless_run() -> LessonRun[Params, Any]:
    return run_lesson(LESSON, headless_params(**SHORT_CHIRP))


@pytest.fixture(scope="module")
def runs() -> dict[str, LessonRun[Params, Any]]:
    cases = {
        "defaults": Params(),
        "passing": PASSING,
        "damped but slow": Params(kp=20.0, ki=5.0, kd=3.0),
    }
    return {name: run_lesson(LESSON, params) for name, params in cases.items()}


def test_the_chirp_is_a_headless_default_and_off_in_the_browser() -> None:
    assert dict(LESSON.headless_defaults) == {"measure_chirp": True}
    assert Params().measure_chirp is False


def test_the_json_reports_margins_crossovers_bandwidth_and_the_chirp_at_set_frequencies(
    headless_run: LessonRun[Params, Any],
) -> None:
    report = json.loads(json.dumps(headless_run.as_json(), allow_nan=False))
    assert set(report) >= MARGIN_KEYS, f"missing {MARGIN_KEYS - set(report)}"
    assert isinstance(report["chirp_bandwidth_hz"], float)
    points = report["chirp"]
    expected = [f for f in REPORT_FREQUENCIES_HZ if f >= SHORT_CHIRP["chirp_start_hz"]]
    # each point sits at its band's excitation centroid: near the requested frequency, a little
    # above it at the sweep's start where the band is clipped to the swept range
    assert [p["frequency_hz"] for p in points] == pytest.approx(expected, rel=0.2)
    assert all(set(p) == POINT_KEYS for p in points), "each point's keys"
    good = [p for p in points if p["good"]]
    assert all(p["good"] for p in points if p["frequency_hz"] >= 2.0), f"points: {points}"
    for p in good:
        assert abs(p["gain_db"] - p["model_gain_db"]) < 1.0, p
        assert abs(p["phase_deg"] - p["model_phase_deg"]) < 10.0, p
    assert report["chirp_bandwidth_hz"] == pytest.approx(report["bandwidth_hz"], rel=0.10)


def test_robot_lab_run_json_gives_the_same_report_with_the_chirp_on(
    headless_run: LessonRun[Params, Any],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import lessons
    from lab.cli import main

    # not registered yet (the lead adds it to lessons/__init__.py): register it for this test
    monkeypatch.setitem(lessons.LESSONS, LESSON.name, LESSON)
    settings = [f"--set={name}={value}" for name, value in SHORT_CHIRP.items()]
    assert main(["run", "frequency_response", "--json", *settings]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["params"]["measure_chirp"] is True, "the chirp is on headless"
    expected = json.loads(json.dumps(headless_run.as_json()))
    assert {key: report[key] for key in expected} == expected


def test_the_lessons_margins_are_python_controls_on_the_same_loop(
    headless_run: LessonRun[Params, Any],
) -> None:
    p, m = headless_run.params, headless_run.metrics
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop = python_control_loop(plant_of(p), _gains(p), p.derivative_cutoff_hz)
        gm, pm, _, w_pc, w_gc, _ = control.stability_margins(loop)
    assert (m.margins.gain_margin_ratio, m.margins.phase_margin_deg) == pytest.approx(
        (gm, pm), rel=1e-4
    )
    assert (m.margins.phase_crossover_rad_s, m.margins.gain_crossover_rad_s) == pytest.approx(
        (w_pc, w_gc), rel=1e-4
    )


def _gains(params: Params) -> Any:
    from lab.controllers.pid import PidGains

    return PidGains(params.kp, params.ki, params.kd)


def independent_check(run: LessonRun[Params, Any]) -> bool:
    """The challenge, recomputed: python-control's margins, bandwidth and step on the sampled
    loop, and the sim's own trace."""
    p = run.params
    loop = python_control_loop(plant_of(p), _gains(p), p.derivative_cutoff_hz)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, *_ = control.stability_margins(loop)
    closed = control.feedback(loop, 1)
    stable = bool(np.all(np.abs(closed.poles()) < 1))
    omega = np.geomspace(0.01, math.pi / H * 0.999, 20000)
    gain = np.abs(closed(np.exp(1j * omega * H)))
    first_below = omega[np.argmax(gain < abs(closed(1.0)) * 10 ** (-3 / 20))]
    response = control.step_response(closed, T=np.arange(2000) * H)
    model_overshoot = 100 * (np.max(np.squeeze(response.outputs)) - 1.0)
    trace = run.result.trace
    after = trace.t_s >= STEP_TIME_S
    deviation = (trace.q[after, 0] - p.operating_angle_rad) / p.step_rad
    final = np.mean(deviation[-100:])
    sim_overshoot = 100 * (np.max(deviation) / final - 1.0)
    settled = bool(np.all(np.abs(deviation[-200:] - final) < 0.02 * abs(final)))
    return bool(
        stable
        and pm >= PM_GOAL_DEG
        and 20 * math.log10(gm) >= GM_GOAL_DB
        and first_below / (2 * math.pi) >= BANDWIDTH_GOAL_HZ
        and settled
        and abs(sim_overshoot - model_overshoot) <= OVERSHOOT_AGREEMENT_PCT
    )


@pytest.mark.parametrize(
    ("name", "passes"), [("defaults", False), ("passing", True), ("damped but slow", False)]
)
def test_the_challenge_outcome_agrees_with_the_independent_check(
    runs: dict[str, LessonRun[Params, Any]], name: str, passes: bool
) -> None:
    run = runs[name]
    outcome = {c.name: c.passed for c in run.challenges}["loop_shaped"]
    assert outcome is passes, f"{name}: the challenge should {'pass' if passes else 'fail'}"
    assert independent_check(run) is passes, f"{name}: the independent check disagrees"


def test_the_model_step_predicts_the_sims_overshoot_and_it_falls_as_pm_rises(
    runs: dict[str, LessonRun[Params, Any]],
) -> None:
    low, high = runs["defaults"].metrics, runs["passing"].metrics
    for m in (low, high):
        assert m.step.overshoot_pct == pytest.approx(m.model_overshoot_pct, abs=1.0), (
            f"sim {m.step.overshoot_pct:.1f} % vs model {m.model_overshoot_pct:.1f} %"
        )
    assert low.margins.phase_margin_deg < 30 and high.margins.phase_margin_deg >= PM_GOAL_DEG
    assert 45 <= low.step.overshoot_pct <= 65 and 25 <= high.step.overshoot_pct <= 35, (
        f"PM {low.margins.phase_margin_deg:.0f}° → {low.step.overshoot_pct:.0f} %, "
        f"PM {high.margins.phase_margin_deg:.0f}° → {high.step.overshoot_pct:.0f} % (the narrative's numbers)"
    )


def margins_of(**changes: Any) -> Any:
    return run_lesson(LESSON, dataclasses.replace(Params(), **changes), duration_s=1.5).metrics


def test_what_to_try_kd_buys_phase_kp_buys_bandwidth_and_lag_costs_gain_margin() -> None:
    base, more_kd, more_kp = margins_of(), margins_of(kd=4.0), margins_of(kp=80.0)
    assert more_kd.margins.phase_margin_deg > base.margins.phase_margin_deg, "Kd raises the PM"
    assert more_kd.step.overshoot_pct < base.step.overshoot_pct, "and lowers the overshoot"
    assert more_kp.margins.gain_crossover_hz > base.margins.gain_crossover_hz, (
        "Kp pushes the crossover up"
    )
    assert (
        more_kp.margins.bandwidth_hz > base.margins.bandwidth_hz
        and more_kp.margins.gain_margin_db < base.margins.gain_margin_db
    )
    for slower in (
        margins_of(derivative_cutoff_hz=10.0),
        margins_of(actuator_lag_s=0.03),
        margins_of(measurement_delay_s=0.015),
    ):
        assert slower.margins.phase_crossover_hz < base.margins.phase_crossover_hz, (
            "the phase crossover drops"
        )
        assert slower.margins.gain_margin_db < base.margins.gain_margin_db, "and the GM with it"


def test_a_derivative_kick_that_saturates_the_motor_takes_the_sim_off_the_linear_model() -> None:
    kicking = Params(kp=300.0, ki=500.0, kd=10.0, derivative_cutoff_hz=200.0)
    big, small = (
        run_lesson(LESSON, dataclasses.replace(kicking, step_rad=s)) for s in (0.02, 0.005)
    )
    alpha = H / (H + 1 / (2 * math.pi * 200.0))
    assert 10.0 * alpha * 0.02 / H == pytest.approx(111.4, abs=0.1), "the kick Kd·α·Δr/h [N·m]"
    peak = np.max(np.abs(big.result.trace.tau_command))
    assert peak > 50.0, f"the command {peak:.0f} N·m should pass the motor's 50 N·m"
    gap = big.metrics.step.overshoot_pct - big.metrics.model_overshoot_pct
    assert gap < -OVERSHOOT_AGREEMENT_PCT, f"sim vs model overshoot differ by {gap:.1f} points"
    assert (big.metrics.step.overshoot_pct, big.metrics.model_overshoot_pct) == pytest.approx(
        (54, 76), abs=1.5
    ), "the narrative's numbers"
    assert np.max(np.abs(small.result.trace.tau_command)) < 50.0
    assert small.metrics.step.overshoot_pct == pytest.approx(
        small.metrics.model_overshoot_pct, abs=1.0
    )


def test_an_unstable_loop_is_reported_and_not_chirped() -> None:
    run = run_lesson(LESSON, headless_params(kp=300.0, ki=500.0, kd=0.0), duration_s=1.0)
    report = json.loads(json.dumps(run.as_json(), allow_nan=False))
    assert report["closed_loop_stable"] is False and report["challenges"]["loop_shaped"] is False
    assert report["chirp"] == [] and report["chirp_bandwidth_hz"] is None


def test_the_report_draws_the_bode_chart_beside_the_step_with_units(
    headless_run: LessonRun[Params, Any],
) -> None:
    figure = new_figure()
    LESSON.draw_report(figure, headless_run)
    labels = {axes.get_ylabel() for axes in figure.axes} | {a.get_xlabel() for a in figure.axes}
    assert {"magnitude [dB]", "phase [deg]", "frequency [Hz]", "time [s]"} <= labels
    assert "angle from q0 [deg]" in labels
    texts = " ".join(t.get_text() for axes in figure.axes for t in axes.texts)
    m = headless_run.metrics
    assert (
        f"PM {m.margins.phase_margin_deg:.1f}°" in texts
        and f"GM {m.margins.gain_margin_db:.1f} dB" in texts
    )
    assert figure_to_rgb(figure).shape == (500, 800, 3)
    save_figure(figure, "/tmp/frequency_response_report.png")


def test_the_chirp_experiment_reports_progress_and_draws_bode_and_nyquist() -> None:
    progress: list[float] = []
    params = Params(chirp_duration_s=10.0, chirp_start_hz=2.0)
    result = EXPERIMENTS[0].run(params, progress.append)
    assert progress[-1] == 1.0 and progress == sorted(progress), f"progress {progress}"
    assert result.summary["good_points"] >= 10
    assert result.summary["max_gain_error_db"] < 1.0
    assert result.summary["max_phase_error_deg"] < 10.0
    json.dumps(result.summary, allow_nan=False)
    figure = new_figure()
    EXPERIMENTS[0].draw(figure, result)
    assert any(line.get_label() == "−1" for axes in figure.axes for line in axes.lines)
    assert figure_to_rgb(figure).shape == (500, 800, 3)


def test_the_chirp_experiment_refuses_an_unstable_loop_naming_what_to_change() -> None:
    with pytest.raises(LabError, match="the closed loop is unstable .* lower Kp or Ki"):
        EXPERIMENTS[0].run(Params(kp=300.0, ki=500.0, kd=0.0), lambda fraction: None)


def test_apply_params_changes_gains_filter_lag_and_delay_of_a_live_simulation() -> None:
    model = LESSON.load_model()
    simulation = build_simulation(model, Params())
    simulation.run(0.3)
    changed = Params(kp=60.0, derivative_cutoff_hz=20.0, measurement_delay_s=0.01, step_rad=0.05)
    apply_params(simulation, changed)
    pid = simulation.controller.pid  # type: ignore[attr-defined]
    assert pid.gains.kp == 60.0 and pid.options.derivative_cutoff_hz == 20.0
    assert simulation.config.measurement_delay_s == 0.01
    assert simulation.reference.final_rad[0] == pytest.approx(0.55)
    assert not simulation.run(0.5).diverged


def test_the_lesson_module_stays_pure() -> None:
    script = textwrap.dedent(
        """
        import sys
        from lab.lesson import run_lesson
        from lab.plots import figure_to_png, new_figure
        from lessons.frequency_response import LESSON
        run = run_lesson(LESSON, LESSON.default_params(), duration_s=0.5)
        figure = new_figure()
        LESSON.draw_report(figure, run)
        figure_to_png(figure)
        print(sorted(m for m in sys.modules if m == "matplotlib.pyplot" or m == "control"
                     or m == "viser" or m.startswith("viser.")))
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]", f"loaded {done.stdout}"
