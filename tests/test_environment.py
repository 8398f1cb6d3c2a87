"""The contact environment: the wall's stiffness is what the slider says, measured with MuJoCo."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lab.errors import LabError
from lab.kinematics import TaskSpace
from lab.sim import environment
from lab.sim.assets import asset_path, load_model
from lab.sim.environment import (
    Environment,
    apply_environment,
    contact_force_n,
    contact_inverse_mass,
    joint_angles_at,
    measure_stiffness,
)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model("arm2.xml")


@pytest.mark.parametrize("stiffness_n_m", [1.0e3, 3.0e4, 3.0e5])
def test_measured_wall_stiffness_equals_the_slider_within_half_a_percent(
    model: mujoco.MjModel, stiffness_n_m: float
) -> None:
    probe = measure_stiffness(model, Environment("wall", 0.7, stiffness_n_m, 10.0))
    assert probe.stiffness_n_m == pytest.approx(stiffness_n_m, rel=0.005), (
        f"the wall should be {stiffness_n_m:g} N/m, MuJoCo measured {probe.stiffness_n_m:.4g} N/m"
    )
    assert probe.penetrations_m[1] == pytest.approx(probe.forces_n[1] / stiffness_n_m, rel=0.01)


def ringing_frequency_hz(stiffness_n_m: float) -> tuple[float, float, float]:
    """(frequency [Hz], Λ along x [kg], Â [1/kg]) of the tip pressed on the wall by 20 N, no
    gravity, no joint damping: it rings about its rest penetration without bouncing off."""
    probe = mujoco.MjModel.from_xml_string(asset_path("arm2.xml").read_text())
    apply_environment(probe, Environment("wall", 0.65, stiffness_n_m, 0.0))
    probe.opt.gravity[:] = 0.0
    probe.dof_damping[:] = 0.0
    data = mujoco.MjData(probe)
    # Start 1 mm into the wall, short of the 2 mm where 20 N balances.
    data.qpos[:] = joint_angles_at(probe, 0.621, 0.8)
    body = probe.body("wrist").id
    x = []
    for _ in range(4000):
        data.xfrc_applied[body, :3] = (20.0, 0.0, 0.0)
        mujoco.mj_step(probe, data)
        x.append(data.site("ee").xpos[0])
    late = np.array(x[-2500:]) - np.mean(x[-2500:])
    rising = np.flatnonzero(np.diff(np.sign(late)) > 0)
    frequency = (len(rising) - 1) / ((rising[-1] - rising[0]) * probe.opt.timestep)
    task = TaskSpace(probe)
    task.update(data.qpos.copy())
    along_x = 1.0 / np.linalg.inv(task.task_inertia_kg)[0, 0]
    return float(frequency), float(along_x), contact_inverse_mass(probe)


def test_tip_on_the_wall_rings_at_the_physical_spring_frequency() -> None:
    """d = CONTACT_IMPEDANCE: the contact is a spring K on the tip's own mass Λ."""
    frequency, mass, _ = ringing_frequency_hz(1.0e4)
    expected = math.sqrt(1.0e4 / mass) / (2 * math.pi)
    assert frequency == pytest.approx(expected, rel=0.02), (
        f"the tip should ring at √(K/Λ) = {expected:.2f} Hz on the wall, rang at {frequency:.2f} Hz"
    )


@pytest.mark.parametrize("impedance", [0.5, 0.9])
def test_a_larger_contact_impedance_adds_the_mass_the_docstring_states(
    monkeypatch: pytest.MonkeyPatch, impedance: float
) -> None:
    monkeypatch.setattr(environment, "CONTACT_IMPEDANCE", impedance)
    frequency, mass, inverse_mass = ringing_frequency_hz(1.0e4)
    added = impedance / ((1 - impedance) * inverse_mass)
    expected = math.sqrt(1.0e4 / (mass + added)) / (2 * math.pi)
    assert frequency == pytest.approx(expected, rel=0.02), (
        f"d = {impedance}: √(K/(Λ + {added:.2f} kg)) = {expected:.2f} Hz, rang at {frequency:.2f} Hz"
    )
    monkeypatch.setattr(environment, "PROBE_SETTLE_S", 8.0)  # the heavier contact settles slower
    static = measure_stiffness(load_model("arm2.xml"), Environment("wall", 0.7, 1.0e4, 10.0))
    assert static.stiffness_n_m == pytest.approx(1.0e4, rel=0.005), "statics do not depend on d"


def test_contact_force_equals_minus_the_wrist_sensor_reading_in_world(
    model: mujoco.MjModel,
) -> None:
    probe = load_model("arm2.xml")
    apply_environment(probe, Environment("wall", 0.65, 2.0e4, 5.0))
    data = mujoco.MjData(probe)
    data.qpos[:] = joint_angles_at(probe, 0.625, 0.8)  # 5 mm into the wall
    mujoco.mj_forward(probe, data)
    force = contact_force_n(probe, data)
    rotation = data.site("ee_sensor").xmat.reshape(3, 3)
    np.testing.assert_allclose(force, -rotation @ data.sensor("ee_force").data, atol=1e-9)
    # K·p exactly only at rest (measured above); mid-motion the solver mixes in a few percent of
    # the unconstrained acceleration.
    assert force[0] == pytest.approx(-2.0e4 * 0.005, rel=0.05), "the wall pushes the tip back (−x)"
    assert abs(force[2]) < 1e-9, "a frictionless wall pushes only along its normal"


def test_free_space_moves_the_wall_out_of_reach(model: mujoco.MjModel) -> None:
    probe = load_model("arm2.xml")
    apply_environment(probe, Environment("wall", 0.65))
    apply_environment(probe, Environment("free", 0.65))
    data = mujoco.MjData(probe)
    data.qpos[:] = joint_angles_at(probe, 0.8, 0.9)
    mujoco.mj_forward(probe, data)
    assert data.ncon == 0, "nothing should touch the tip in free space"
    with pytest.raises(LabError, match="free space"):
        measure_stiffness(probe, Environment("free"))


def test_an_environment_names_a_bad_stiffness() -> None:
    with pytest.raises(LabError, match="stiffness_n_m.*-5"):
        Environment("wall", 0.7, -5.0)
    with pytest.raises(LabError, match="'glass'"):
        Environment("glass")  # type: ignore[arg-type]
