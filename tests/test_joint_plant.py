"""``lab.tuning.joint_plant``: the simulated joint (brake, actuator lag, measurement delay) against
its linear model, and the gains the rules tune from it, closed-loop on the sim."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from tuning_plants import HORIZONTAL_JOINT, LOADED_JOINT, MGL, percent_off

from lab.analysis import step_metrics
from lab.controllers import OperatingPointPid, Pid, PidGains
from lab.sim import StepReference
from lab.tuning import (
    JointPlant,
    TuningError,
    decay_ratio,
    joint_linear_model,
    relay_experiment,
    tyreus_luyben,
    ultimate_from_margins,
    ultimate_gain_search,
    ziegler_nichols,
)
from lab.tuning.joint_plant import LawController
from lab.tuning.ultimate_gain import Proportional


def test_the_brake_lets_the_lag_take_the_load_before_the_joint_is_released() -> None:
    plant = LOADED_JOINT
    law = Proportional(kp=0.0, bias=plant.gravity_torque_nm())
    simulation = plant.simulation(LawController(law, 0.001))
    trace = plant.run(simulation, plant.brake_time_s + 1.0)
    braked = trace.t_s < plant.brake_time_s
    assert np.all(trace.q[braked, 0] == plant.operating_angle_rad), "braked, the joint stays at q0"
    drift = float(np.abs(trace.q[:, 0] - plant.operating_angle_rad).max())
    assert drift < 1e-5, (
        f"released once the lag carries g(q0), the bias alone holds the joint: it drifted "
        f"{drift:.2g} rad in the second after release"
    )


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [
        ({"actuator_lag_s": -0.01}, "actuator_lag_s = -0.01"),
        ({"measurement_delay_s": math.nan}, "measurement_delay_s = nan"),
        ({"operating_angle_rad": math.inf}, "operating_angle_rad = inf"),
        ({"torque_limit_nm": 0.0}, "torque_limit_nm = 0.0"),
    ],
)
def test_a_joint_plant_refuses_a_bad_configuration(kwargs: dict[str, Any], named: str) -> None:
    with pytest.raises(TuningError) as raised:
        JointPlant(**kwargs)
    assert named in str(raised.value), f"the message should name {named!r}: {raised.value}"


def test_a_joint_plant_needs_a_one_joint_model() -> None:
    with pytest.raises(TuningError, match="arm2.xml has 2 actuators"):
        JointPlant(model_file="arm2.xml").load_model()


def test_the_relay_on_the_sim_joint_matches_the_margins_of_its_linear_model() -> None:
    plant = LOADED_JOINT
    model = ultimate_from_margins(joint_linear_model(plant))
    result = relay_experiment(plant, 0.05)
    assert result.bias == pytest.approx(MGL * math.sin(0.5)), "the relay switches about g(q0)"
    assert abs(percent_off(result.ku, model.ku)) < 10, (
        f"relay Ku = {result.ku:.4g} N·m/rad on the sim should be within 10 % of the linear "
        f"model's gain margin {model.ku:.4g} ({percent_off(result.ku, model.ku):+.1f} %)"
    )
    assert abs(percent_off(result.tu, model.tu)) < 10, (
        f"relay Tu = {result.tu:.4g} s should be within 10 % of 2π/ω_pc = {model.tu:.4g} s "
        f"({percent_off(result.tu, model.tu):+.1f} %)"
    )


@pytest.mark.slow
def test_on_the_horizontal_arm_the_relay_reads_low_but_the_search_finds_ku() -> None:
    """Held horizontal, the joint is nearly a double integrator: its phase creeps along −180°,
    so the relay's small first-harmonic phase error becomes a large error in ω and Ku."""
    plant = HORIZONTAL_JOINT
    model = ultimate_from_margins(joint_linear_model(plant))
    relay = relay_experiment(plant, 0.01)
    search = ultimate_gain_search(plant, 0.3, 5.0, step=0.005, duration_s=25.0, dt_s=0.002)
    assert (
        abs(percent_off(search.ku, model.ku)) < 5 and abs(percent_off(search.tu, model.tu)) < 5
    ), (
        f"the search should find Ku = {model.ku:.4g}, Tu = {model.tu:.4g} s within 5 %: "
        f"got {search.ku:.4g}, {search.tu:.4g} s"
    )
    assert percent_off(relay.ku, model.ku) < -5, (
        f"the relay should read Ku low here: {relay.ku:.4g} vs {model.ku:.4g}"
    )


STEP_RAD = 0.002  # small: at horizontal, gravity's −m g l δ²/2 already bends a 0.01 rad step
STEP_TIME_S = 1.5  # after the brake (1 s) is released


def sim_step_response(plant: JointPlant, gains: PidGains) -> tuple[float, float]:
    """Decay ratio and overshoot [%] of a STEP_RAD step about q0 on the simulated joint."""
    q0 = plant.operating_angle_rad
    reference = StepReference(np.array([q0]), np.array([q0 + STEP_RAD]), STEP_TIME_S)
    controller = OperatingPointPid(Pid(gains, 0.001), plant.gravity_torque_nm())
    trace = plant.run(plant.simulation(controller, reference), 40.0)
    q = trace.q[:, 0]
    metrics = step_metrics(trace.t_s, q, trace.q_ref[:, 0], step_time_s=STEP_TIME_S, y_initial=q0)
    after = trace.t_s >= STEP_TIME_S
    return decay_ratio(q[after], metrics.final_value, q0), metrics.overshoot_pct


@pytest.fixture(scope="module")
def horizontal_steps() -> dict[str, tuple[float, float]]:
    relay = relay_experiment(HORIZONTAL_JOINT, 0.01)
    return {
        "zn": sim_step_response(HORIZONTAL_JOINT, ziegler_nichols(relay.ku, relay.tu).gains),
        "tl": sim_step_response(HORIZONTAL_JOINT, tyreus_luyben(relay.ku, relay.tu).gains),
    }


@pytest.mark.slow
def test_ziegler_nichols_gains_from_the_sim_relay_give_a_decay_ratio_near_a_quarter(
    horizontal_steps: dict[str, tuple[float, float]],
) -> None:
    ratio, overshoot = horizontal_steps["zn"]
    assert 0.1 < ratio < 0.5, (
        f"ZN PID from the relay's Ku, Tu should decay by 0.1–0.5 per cycle (ZN aimed at 1/4); "
        f"the second overshoot was {ratio:.2f} of the first (overshoot {overshoot:.0f} %)"
    )


@pytest.mark.slow
def test_tyreus_luyben_overshoots_less_than_ziegler_nichols_on_the_sim(
    horizontal_steps: dict[str, tuple[float, float]],
) -> None:
    zn, tl = horizontal_steps["zn"][1], horizontal_steps["tl"][1]
    assert tl < zn, f"TL detunes ZN, so it should overshoot less: TL {tl:.0f} % vs ZN {zn:.0f} %"
