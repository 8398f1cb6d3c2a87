"""The Ziegler–Nichols lesson: its gains follow the tables, its experiments measure the model's
Ku and Tu on the sim, and its challenges are reachable."""

from __future__ import annotations

import dataclasses
import json
import math

import control
import numpy as np
import pytest

from lab.cli import main
from lab.lesson import ExperimentResult, run_lesson
from lab.plots import figure_to_rgb, new_figure
from lab.tuning import (
    joint_linear_model,
    tyreus_luyben,
    ultimate_from_margins,
    ziegler_nichols,
)
from lessons.ziegler_nichols import LESSON
from lessons.ziegler_nichols import experiments as experiments_module
from lessons.ziegler_nichols import model as model_module
from lessons.ziegler_nichols.experiments import EXPERIMENTS
from lessons.ziegler_nichols.model import Params, plant_of

DEFAULTS = Params()


@pytest.fixture(scope="module")
def margins() -> tuple[float, float]:
    """Ku, Tu of the default joint from python-control's margins of its linear model."""
    system = joint_linear_model(plant_of(DEFAULTS), pade_order=5)
    gm, _, wpc, _ = control.margin(system)
    return float(gm), 2 * np.pi / float(wpc)


@pytest.fixture(scope="module")
def default_run():  # type: ignore[no-untyped-def]
    return run_lesson(LESSON, DEFAULTS)


def test_the_model_ku_and_tu_are_the_linear_models_margins(default_run, margins) -> None:  # type: ignore[no-untyped-def]
    metrics = default_run.metrics
    assert (metrics.ku_model, metrics.tu_model) == pytest.approx(margins, rel=0.01), (
        f"the lesson's Ku, Tu {metrics.ku_model:.4g}, {metrics.tu_model:.4g} s should be the gain "
        f"margin and 2π/ω_pc of the linear model: {margins[0]:.4g}, {margins[1]:.4g} s"
    )
    assert ultimate_from_margins(joint_linear_model(plant_of(DEFAULTS))) == pytest.approx(
        margins, rel=0.01
    ), "lab.tuning's margins agree"


def test_each_rules_gains_are_the_table_applied_to_the_models_ku_and_tu(
    default_run, margins
) -> None:  # type: ignore[no-untyped-def]
    ku, tu = margins
    expected = {
        "manual_p": {"kp": DEFAULTS.kp, "ki": 0.0, "kd": 0.0},
        "zn_p": ziegler_nichols(ku, tu, "p").gains,
        "zn_pi": ziegler_nichols(ku, tu, "pi").gains,
        "zn_pid": ziegler_nichols(ku, tu, "pid").gains,
        "tyreus_luyben": tyreus_luyben(ku, tu, "pid").gains,
    }
    gains = default_run.metrics.gains
    for rule, want in expected.items():
        want = want if isinstance(want, dict) else dataclasses.asdict(want)
        got = dataclasses.asdict(gains[rule])
        assert got == pytest.approx(want, rel=0.02, abs=1e-12), (
            f"{rule}: the lesson's gains {got} should be the table's {want} within 2 %"
        )
    assert set(gains) == set(model_module.RULES), "one set of gains per rule"


def test_the_relay_experiment_measures_ku_and_tu_within_10_percent(margins) -> None:  # type: ignore[no-untyped-def]
    summary = EXPERIMENTS[1].run(DEFAULTS, lambda fraction: None).summary
    for key, truth in zip(("ku", "tu"), margins, strict=True):
        assert summary[key] == pytest.approx(truth, rel=0.10), (
            f"the relay's {key} = {summary[key]:.4g} should be within 10 % of the model's {truth:.4g}"
        )


def test_tyreus_luyben_overshoots_less_than_ziegler_nichols_pid() -> None:
    results = experiments_module.compare(DEFAULTS)
    tl, zn = results["tyreus_luyben"][0].step, results["zn_pid"][0].step
    assert tl.overshoot_pct < zn.overshoot_pct, (
        f"Tyreus–Luyben detunes ZN, so it should overshoot less: "
        f"TL {tl.overshoot_pct:.1f} % vs ZN PID {zn.overshoot_pct:.1f} %"
    )


PASSING = {
    "ku_by_hand": Params(rule="manual_p", kp=1.33),
    "quarter_decay": Params(rule="zn_pid", operating_angle_rad=1.57, step_rad=0.005),
}


@pytest.mark.parametrize("name", sorted(PASSING))
def test_a_good_parameter_set_passes_the_challenge_and_the_defaults_fail_it(
    name: str,
    default_run,  # type: ignore[no-untyped-def]
) -> None:
    passed = {c.name: c.passed for c in run_lesson(LESSON, PASSING[name]).challenges}
    assert passed[name], f"{PASSING[name]} should pass {name}"
    assert not {c.name: c.passed for c in default_run.challenges}[name], (
        f"the defaults should not already pass {name}"
    )


def test_the_cli_reports_measured_and_model_ku_tu_gains_and_each_rules_metrics(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["run", "ziegler_nichols", "--json", "--set", "measure_on_sim=true"]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("ku", "tu", "ku_model", "tu_model"):
        assert isinstance(report[key], float), f"{key} should be measured, got {report[key]!r}"
    assert report["ku"] == pytest.approx(report["ku_model"], rel=0.1), "relay Ku ≈ model Ku"
    assert set(report["gains"]) == set(model_module.RULES), "gains of every rule"
    assert set(report["rule_metrics"]) == set(model_module.COMPARED), "metrics of every rule"
    assert "overshoot_pct" in report["rule_metrics"]["zn_pid"]


@pytest.mark.parametrize("experiment", EXPERIMENTS, ids=lambda e: e.name)
def test_every_experiment_runs_reports_progress_and_draws(experiment) -> None:  # type: ignore[no-untyped-def]
    fractions: list[float] = []
    result = experiment.run(DEFAULTS, fractions.append)
    assert isinstance(result, ExperimentResult) and result.markdown
    json.dumps(result.summary)
    assert fractions and fractions[-1] == 1.0, f"progress should end at 1, got {fractions}"
    assert np.all(np.diff(fractions) > 0), f"progress should rise: {fractions}"
    figure = new_figure()
    experiment.draw(figure, result)
    pixels = figure_to_rgb(figure)
    assert np.count_nonzero(np.any(pixels < 200, axis=2)) > 1000, "the figure should draw lines"


def test_the_lesson_runs_short_and_draws_its_report() -> None:
    short = run_lesson(LESSON, DEFAULTS, duration_s=0.5)
    assert not short.diverged and np.isfinite(short.result.trace.q).all()
    json.dumps(short.as_json(), allow_nan=False)
    figure = new_figure()
    LESSON.draw_report(figure, short)
    assert np.ptp(figure_to_rgb(figure)) > 0, "the report should not be blank"


def test_the_live_relay_settles_into_the_limit_cycle_the_relay_experiment_measures() -> None:
    from lab.tuning.oscillation import measure_oscillation

    params = dataclasses.replace(Params(), live_relay=True, step_rad=0.0)
    run = run_lesson(LESSON, params, duration_s=25.0)  # the cycle builds up over ~10 periods
    assert not run.diverged
    trace = run.result.trace
    late = trace.t_s > 15.0
    cycle = measure_oscillation(trace.t_s[late], trace.q[late, 0], cycles=3)
    assert cycle is not None, "the live relay should oscillate steadily"
    ku_live = 4 * params.relay_amplitude_nm / (math.pi * cycle.first_harmonic_amplitude)
    measured = json.loads(_cli_json())
    assert ku_live == pytest.approx(measured["ku"], rel=0.1), (ku_live, measured["ku"])
    assert cycle.period_s == pytest.approx(measured["tu"], rel=0.05)


def _cli_json() -> str:
    import contextlib
    import io

    from lab.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["run", "ziegler_nichols", "--json"]) == 0
    return out.getvalue()


def test_robot_lab_run_measures_ku_and_tu_on_the_sim_by_default() -> None:
    report = json.loads(_cli_json())
    assert report["ku"] is not None and report["tu"] is not None
    assert report["rule_metrics"], "the rule comparison should be in the headless report"


def test_cohen_coon_from_the_ringing_pendulums_fopdt_fit_rings_up_at_half_a_radian() -> None:
    from lessons.ziegler_nichols.experiments import compare
    from lessons.ziegler_nichols.model import model_gains, ultimate_model

    params = Params()
    ku, _ = ultimate_model(plant_of(params))
    cohen_coon = model_gains(params)["cohen_coon"]
    assert cohen_coon.kp > ku, f"Cohen–Coon's Kp {cohen_coon.kp:.2f} should exceed Ku {ku:.2f} here"
    ratios = {rule: ringing.peak_ratio for rule, (ringing, _) in compare(params).items()}
    assert ratios["cohen_coon"] > 1.0, f"above Ku the loop should ring up: {ratios}"
    assert all(r < 1.0 for rule, r in ratios.items() if rule != "cohen_coon"), ratios
