"""The Ziegler–Nichols lesson's one-button experiments: the ultimate-gain search, the relay
test, the open-loop step with its FOPDT fit, and the comparison of the rules."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from lab.lesson import (
    Experiment,
    ExperimentResult,
)
from lab.plots.step_response import settling_text
from lab.results import to_json
from lab.sim.reference import StepReference
from lab.sim.simulation import ProgressCallback
from lab.sim.trace import Trace
from lab.tuning import (
    fit_fopdt,
    relay_experiment,
    ultimate_gain_search,
)
from lessons.ziegler_nichols.model import (
    COMPARE_DURATION_S,
    COMPARED,
    OPEN_LOOP_DURATION_S,
    OPEN_LOOP_STEP_NM,
    STEP_TIME_S,
    OpenLoopStep,
    Params,
    RingingStep,
    model_gains,
    operating_point_pid,
    plant_of,
    ringing_step,
    ultimate_model,
)

# -- experiments ---------------------------------------------------------------------------------


def run_relay(params: Params) -> Any:
    return relay_experiment(
        plant_of(params), params.relay_amplitude_nm, params.relay_hysteresis_rad
    )


def _gain_search_run(params: Params, progress: ProgressCallback) -> ExperimentResult:
    progress(0.05)
    plant = plant_of(params)
    ku_model, tu_model = ultimate_model(plant)
    search = ultimate_gain_search(
        plant, 0.4 * ku_model, 3.0 * ku_model, step=params.step_rad, duration_s=10.0
    )
    progress(1.0)
    trials = [(t.kp, t.peak_ratio) for t in search.trials]
    summary = {
        "ku": search.ku,
        "tu": search.tu,
        "trials": len(trials),
        "ku_model": ku_model,
        "tu_model": tu_model,
    }
    markdown = (
        f"{len(trials)} P-only trials bracket Ku = **{search.ku:.3g} N·m/rad** (model {ku_model:.3g}), "
        f"Tu = **{search.tu:.3g} s** (model {tu_model:.3g}): below Ku the ringing decays, above it grows."
    )
    data = {
        "trials": trials,
        "ku": search.ku,
        "t": search.trace.t_s,
        "y": search.trace.y,
        "kp": search.trials[-1].kp,
    }
    return ExperimentResult(summary, markdown, data)


def _gain_search_draw(figure: Figure, result: ExperimentResult) -> None:
    data = result.data
    ratios, trace = figure.subplots(2, 1)
    kp, rho = zip(*data["trials"], strict=True)
    ratios.semilogy(kp, np.clip(rho, 1e-3, 1e3), "o")
    ratios.axhline(1.0, color="k", lw=0.8)
    ratios.axvline(data["ku"], color="tab:red", ls="--", label=f"Ku = {data['ku']:.3g}")
    ratios.set_xlabel("Kp [N·m/rad]")
    ratios.set_ylabel("peak ratio per cycle")
    ratios.legend(fontsize=8)
    trace.plot(data["t"], data["y"])
    trace.set_xlabel("time [s]")
    trace.set_ylabel("measured angle [rad]")
    trace.set_title("the trial closest to a sustained ringing")


def _relay_run(params: Params, progress: ProgressCallback) -> ExperimentResult:
    progress(0.05)
    relay = run_relay(params)
    ku_model, tu_model = ultimate_model(plant_of(params))
    progress(1.0)
    ku_off, tu_off = 100 * (relay.ku / ku_model - 1), 100 * (relay.tu / tu_model - 1)
    summary = {
        "ku": relay.ku,
        "tu": relay.tu,
        "amplitude_rad": relay.amplitude,
        "ku_model": ku_model,
        "tu_model": tu_model,
        "ku_error_pct": ku_off,
        "tu_error_pct": tu_off,
    }
    markdown = (
        f"Limit cycle of amplitude a = {relay.amplitude:.3g} rad for d = {relay.relay_amplitude:g} N·m: "
        f"Ku = 4d/(πa) = **{relay.ku:.3g} N·m/rad** ({ku_off:+.1f} % from the model), "
        f"Tu = **{relay.tu:.3g} s** ({tu_off:+.1f} %)."
    )
    trace = relay.trace
    data = {"t": trace.t_s, "u": trace.u, "y": trace.y, "q0": trace.operating_point, **summary}
    return ExperimentResult(summary, markdown, data)


def _relay_draw(figure: Figure, result: ExperimentResult) -> None:
    data = result.data
    angle, torque = figure.subplots(2, 1, sharex=True)
    angle.plot(data["t"], data["y"])
    angle.axhline(data["q0"], color="k", lw=0.8)
    angle.set_ylabel("measured angle [rad]")
    angle.set_title(
        f"a = {data['amplitude_rad']:.3g} rad, Tu = {data['tu']:.3g} s → Ku = {data['ku']:.3g} N·m/rad"
    )
    torque.plot(data["t"], data["u"], color="tab:red")
    torque.set_ylabel("relay torque [N·m]")
    torque.set_xlabel("time [s]")


def open_loop_step(params: Params) -> tuple[np.ndarray, np.ndarray, float]:
    """Time, measured angle and step time of a torque step τ0 → τ0 + OPEN_LOOP_STEP_NM on the sim."""
    plant = plant_of(params)
    controller = OpenLoopStep(plant.gravity_torque_nm(), plant.brake_time_s)
    trace = plant.run(
        plant.simulation(controller), plant.brake_time_s + OPEN_LOOP_DURATION_S, math.inf
    )
    return trace.t_s, trace.q_measured[:, 0], plant.brake_time_s


def _fopdt_run(params: Params, progress: ProgressCallback) -> ExperimentResult:
    progress(0.05)
    t, y, t0 = open_loop_step(params)
    progress(0.7)
    fit = fit_fopdt(t, y, OPEN_LOOP_STEP_NM, step_time_s=t0)
    progress(1.0)
    K, L, T = fit.tangent
    summary = {"K": K, "L": L, "T": T, "rms_error_rad": fit.rms_error_tangent}
    markdown = (
        f"Tangent fit: K = {K:.3g} rad/(N·m), L = {L:.3g} s, T = {T:.3g} s. The joint rings "
        "(a lightly damped pendulum), so a first-order model fits it poorly; Cohen–Coon's gains "
        "rest on this fit."
    )
    return ExperimentResult(summary, markdown, {"t": t, "y": y, "t0": t0, "fit": fit})


def _fopdt_draw(figure: Figure, result: ExperimentResult) -> None:
    data, fit = result.data, result.data["fit"]
    axes = figure.subplots()
    t, t0 = data["t"], data["t0"]
    axes.plot(t, data["y"], label="measured angle")
    axes.plot(
        t, fit.tangent.response(t, OPEN_LOOP_STEP_NM, t0, fit.y_initial), label="FOPDT (tangent)"
    )
    t_line = np.linspace(t0, fit.steepest_time_s + fit.tangent.T, 50)
    y_star = float(np.interp(fit.steepest_time_s, t, data["y"]))
    axes.plot(
        t_line,
        y_star + fit.steepest_slope * (t_line - fit.steepest_time_s),
        "k--",
        lw=0.8,
        label="tangent",
    )
    axes.set_ylim(np.min(data["y"]) - 0.01, np.max(data["y"]) + 0.01)
    axes.set_xlabel("time [s]")
    axes.set_ylabel("angle [rad]")
    axes.set_title(f"K = {fit.tangent.K:.3g}, L = {fit.tangent.L:.3g} s, T = {fit.tangent.T:.3g} s")
    axes.legend(fontsize=8)


def compare(
    params: Params, progress: ProgressCallback | None = None
) -> dict[str, tuple[RingingStep, Trace]]:
    """Each rule's step on the sim (model Ku, Tu; Cohen–Coon from the model's FOPDT fit)."""
    plant = plant_of(params)
    q0, tau0 = params.operating_angle_rad, plant.gravity_torque_nm()
    gains = model_gains(params)
    step_time = plant.brake_time_s + STEP_TIME_S
    reference = StepReference(np.array([q0]), np.array([q0 + params.step_rad]), step_time)
    results = {}
    for k, rule in enumerate(COMPARED):
        controller = operating_point_pid(gains[rule], tau0, params.torque_limit_nm)
        trace = plant.run(plant.simulation(controller, reference), step_time + COMPARE_DURATION_S)
        results[rule] = (ringing_step(trace, step_time, q0, q0 + params.step_rad), trace)
        if progress is not None:
            progress((k + 1) / len(COMPARED))
    return results


def _compare_run(params: Params, progress: ProgressCallback) -> ExperimentResult:
    results = compare(params, progress)
    summary = to_json({rule: response for rule, (response, _) in results.items()})
    markdown = "| rule | overshoot [%] | settling [s] | decay ratio | peak torque [N·m] |\n|---|---|---|---|---|\n"
    markdown += "\n".join(
        f"| {rule} | {m.step.overshoot_pct:.1f} | {settling_text(m.step, '.2f')} | {m.decay_ratio:.2f} | {m.step.peak_abs_input:.2f} |"
        for rule, (m, _) in results.items()
    )
    data = {rule: (trace.t_s, trace.q[:, 0], metrics) for rule, (metrics, trace) in results.items()}
    return ExperimentResult(
        summary, markdown, {"runs": data, "q0": params.operating_angle_rad, "step": params.step_rad}
    )


def _compare_draw(figure: Figure, result: ExperimentResult) -> None:
    axes = figure.subplots()
    q0, size = result.data["q0"], result.data["step"]
    for rule, (t, q, m) in result.data["runs"].items():
        label = f"{rule}: OS {m.step.overshoot_pct:.0f} %, Ts {settling_text(m.step, '.1f')}, DR {m.decay_ratio:.2f}"
        axes.plot(t, (q - q0) / size, label=label)
    axes.axhline(1.0, color="k", lw=0.8, ls="--")
    axes.set_ylim(-0.5, 2.5)
    axes.set_xlabel("time [s]")
    axes.set_ylabel("(q − q0) / step")
    axes.legend(fontsize=7)


EXPERIMENTS = (
    Experiment(
        "ultimate_gain_search",
        "Ultimate gain search",
        "P-only trials: raise Kp until the ringing is sustained, then bisect.",
        _gain_search_run,
        _gain_search_draw,
    ),
    Experiment(
        "relay_test",
        "Relay test",
        "A relay τ0 ± d drives a limit cycle: Ku = 4d/(πa), Tu its period.",
        _relay_run,
        _relay_draw,
    ),
    Experiment(
        "fopdt_fit",
        "Open-loop step and FOPDT fit",
        f"A {OPEN_LOOP_STEP_NM:g} N·m torque step without feedback, fitted with K e^(-Ls)/(Ts + 1).",
        _fopdt_run,
        _fopdt_draw,
    ),
    Experiment(
        "compare_rules",
        "Compare the rules",
        "The step with ZN P, PI, PID, Tyreus–Luyben and Cohen–Coon on the same axes.",
        _compare_run,
        _compare_draw,
    ),
)
