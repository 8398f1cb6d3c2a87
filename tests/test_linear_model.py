"""``lab.tuning.linear_model``: Ku and Tu from the margins of textbook plants against their closed
forms (see :mod:`tuning_plants`), and the joint's parameters read from MuJoCo."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from tuning_plants import DAMPING, INERTIA, LOADED_JOINT, MGL, PLANT_IDS, TEXTBOOK_PLANTS, s

from lab.tuning import (
    JointPlant,
    TuningError,
    joint_linear_model,
    joint_parameters,
    ultimate_from_margins,
)


@pytest.mark.parametrize(("name", "plant", "delay_s", "ku", "tu"), TEXTBOOK_PLANTS, ids=PLANT_IDS)
def test_ultimate_from_margins_equals_the_closed_form(
    name: str, plant: object, delay_s: float, ku: float, tu: float
) -> None:
    found = ultimate_from_margins(plant, delay_s=delay_s)
    assert found == pytest.approx((ku, tu), rel=1e-9), (
        f"{name}: Ku = {ku:.6g}, Tu = {tu:.6g} s in closed form; the margins gave {found}"
    )


def test_ultimate_from_margins_of_a_pade_approximated_delay_is_close_to_the_exact_one() -> None:
    numerator, denominator = control.pade(1.0, 5)
    found = ultimate_from_margins(control.tf(numerator, denominator) / (s + 1))
    exact = ultimate_from_margins(1 / (s + 1), delay_s=1.0)
    assert found == pytest.approx(exact, rel=1e-4), (
        f"a 5th-order Padé of e^-s should give nearly the exact Ku, Tu: {found} vs {exact}"
    )


def test_ultimate_from_margins_refuses_a_plant_that_never_reaches_minus_180_degrees() -> None:
    with pytest.raises(TuningError, match="never crosses -180°"):
        ultimate_from_margins(1 / (s + 1))


@pytest.mark.parametrize("q0", [0.0, 0.5, 1.2, math.pi / 2])
def test_joint_parameters_are_the_documented_ones_read_from_mujoco(q0: float) -> None:
    found = joint_parameters(JointPlant(q0))
    expected = (INERTIA, DAMPING, MGL * math.cos(q0), MGL * math.sin(q0))
    got = (
        found.inertia_kg_m2,
        found.damping_nms_rad,
        found.stiffness_nm_rad,
        found.gravity_torque_nm,
    )
    assert got == pytest.approx(expected, rel=1e-6, abs=1e-7), (
        f"at q0 = {q0} rad joint.xml has I = 0.26 kg·m², b = 0.1 N·m·s/rad, "
        f"k = m g l cos q0 = {expected[2]:.6g} N·m/rad, g = m g l sin q0 = {expected[3]:.6g} N·m; "
        f"MuJoCo gave {found}"
    )


def test_joint_linear_model_is_the_lagged_delayed_pendulum() -> None:
    plant = LOADED_JOINT
    model = joint_linear_model(plant, pade_order=3)
    k = MGL * math.cos(plant.operating_angle_rad)
    for omega in (0.3, 2.0, 5.0):
        jw = 1j * omega
        exact = np.exp(-jw * plant.measurement_delay_s) / (
            (plant.actuator_lag_s * jw + 1) * (INERTIA * jw**2 + DAMPING * jw + k)
        )
        got = complex(model(jw))
        assert abs(got - exact) <= 1e-6 * abs(exact), (
            f"G(j{omega}) should be e^(-jωθ)/((T_a jω + 1)(I (jω)² + b jω + m g l cos q0)) = "
            f"{exact:.6g}; the model gave {got:.6g}"
        )
    assert len(model.poles()) == 3 + 3, "two pendulum poles, one lag pole, three Padé poles"
