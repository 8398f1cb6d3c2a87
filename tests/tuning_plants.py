"""Textbook plants whose ultimate gain Ku and period Tu are known in closed form, and the
simulated joints the tuning tests share (not a test module).

* 1/(s+1)³: the phase is −3·atan ω = −π at ω = √3, |G| = 1/8 there: Ku = 8, Tu = 2π/√3;
* 1/((s+1)(0.5s+1)(0.2s+1)) = 1/(0.1s³ + 0.8s² + 1.7s + 1): the imaginary part 1.7ω − 0.1ω³
  vanishes at ω = √17, where the real part is 1 − 0.8·17 = −12.6: Ku = 12.6, Tu = 2π/√17;
* e^{-s}/(s+1): −atan ω − ω = −π, solved numerically; Ku = √(1 + ω²).
"""

from __future__ import annotations

import math

import control
from scipy.optimize import brentq

from lab.tuning import JointPlant

s = control.tf("s")
MGL = 1.0 * 9.81 * 0.5  # joint.xml: m g l [N·m]
INERTIA = 0.26  # joint.xml: I = I_c + m l² [kg·m²]
DAMPING = 0.1  # joint.xml: b [N·m·s/rad]


def fopdt_ultimate_frequency() -> float:
    """ω solving −atan ω − ω = −π (the phase crossover of e^{-s}/(s+1))."""
    return float(brentq(lambda w: math.atan(w) + w - math.pi, 0.5, 3.0))


W_FOPDT = fopdt_ultimate_frequency()

# name, plant, dead time [s], closed-form Ku, closed-form Tu [s]
TEXTBOOK_PLANTS = [
    ("1/(s+1)^3", 1 / (s + 1) ** 3, 0.0, 8.0, 2 * math.pi / math.sqrt(3)),
    (
        "3 lags",
        1 / ((s + 1) * (0.5 * s + 1) * (0.2 * s + 1)),
        0.0,
        12.6,
        2 * math.pi / math.sqrt(17),
    ),
    ("e^-s/(s+1)", 1 / (s + 1), 1.0, math.sqrt(1 + W_FOPDT**2), 2 * math.pi / W_FOPDT),
]
PLANT_IDS = [case[0] for case in TEXTBOOK_PLANTS]

#: The simulated joint where the relay is checked against the linear model: hanging 0.5 rad
#: out, gravity loads it with m g l sin 0.5 = 2.35 N·m.
LOADED_JOINT = JointPlant(operating_angle_rad=0.5, actuator_lag_s=0.05, measurement_delay_s=0.03)
#: The same joint held horizontal (the JointPlant default), where Ziegler–Nichols applies.
HORIZONTAL_JOINT = JointPlant(math.pi / 2, actuator_lag_s=0.05, measurement_delay_s=0.03)


def percent_off(value: float, expected: float) -> float:
    return 100.0 * (value / expected - 1.0)
