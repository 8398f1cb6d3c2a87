"""The lesson's challenges, checked on the simulation: a wrong model tolerated by computed
torque, a payload absorbed by the robust term without chattering, and what the model buys over
PD + gravity at speed 2 (the comparison). Each arm has its own numbers (:data:`THRESHOLDS`),
read from the run's ``arm``; checks are module-level functions (a lesson is pickled into the
server's render process by reference)."""

from __future__ import annotations

import dataclasses

from lab.lesson import Challenge
from lessons.computed_torque.model import Metrics, Params


@dataclasses.dataclass(frozen=True)
class Thresholds:
    """The challenges' numbers for one arm (chosen from measurements: see the tests).

    Attributes:
        model_error_pct: The smallest |mass error| the model-error challenge needs [%] …
        computed_tool_mm: … where computed torque must keep the tool within this [mm].
        payload_kg: The smallest unknown payload the robust challenge needs [kg] …
        robust_tool_mm: … where the robust law must keep the tool within this [mm] …
        robust_chattering: … with the chattering below this [N²·m²].
        lag_factor: PD + gravity's tool error over computed torque's, at speed 2.
    """

    model_error_pct: float
    computed_tool_mm: float
    payload_kg: float
    robust_tool_mm: float
    robust_chattering: float
    lag_factor: float


#: Each arm's numbers, by the ``arm`` parameter's value.
THRESHOLDS = {
    "arm2": Thresholds(
        model_error_pct=20.0,
        computed_tool_mm=4.0,
        payload_kg=1.0,
        robust_tool_mm=2.0,
        robust_chattering=1e-3,
        lag_factor=5.0,
    ),
    "arm7": Thresholds(
        model_error_pct=20.0,
        computed_tool_mm=2.5,
        payload_kg=3.0,
        robust_tool_mm=0.5,
        robust_chattering=1e-3,
        lag_factor=5.0,
    ),
}


def on_circle(params: Params) -> bool:
    return params.trajectory == "circle" and params.speed >= 1.0


def model_error_tolerated(params: Params, metrics: Metrics) -> bool:
    t = THRESHOLDS[params.arm]
    return (
        on_circle(params)
        and params.controller == "computed_torque"
        and params.payload_kg == 0
        and abs(params.mass_error_pct) >= t.model_error_pct
        and metrics.tracking.max_tool_error_m < t.computed_tool_mm / 1e3
    )


def robust_and_quiet(params: Params, metrics: Metrics) -> bool:
    t = THRESHOLDS[params.arm]
    return (
        on_circle(params)
        and params.controller == "robust"
        and params.payload_kg >= t.payload_kg
        and metrics.tracking.max_tool_error_m < t.robust_tool_mm / 1e3
        and metrics.tracking.chattering < t.robust_chattering
    )


def feedforward_pays(params: Params, metrics: Metrics) -> bool:
    t = THRESHOLDS[params.arm]
    compared = metrics.comparison
    if not ({"pd_gravity", "computed_torque"} <= set(compared)):
        return False
    pd, ct = compared["pd_gravity"], compared["computed_torque"]
    return (
        params.trajectory == "circle"
        and params.speed >= 2.0
        and pd.max_tool_error_m > t.lag_factor * ct.max_tool_error_m
    )


def _per_arm(field: str, unit: str) -> str:
    """A threshold of both arms in words: ``4 mm on arm2, 2.5 mm on arm7``."""
    return ", ".join(f"{getattr(t, field):g} {unit} on {arm}" for arm, t in THRESHOLDS.items())


def _same_on_every_arm(field: str) -> float:
    (value,) = {getattr(t, field) for t in THRESHOLDS.values()}
    return float(value)


CHALLENGES: tuple[Challenge[Params, Metrics], ...] = (
    Challenge(
        "model_error_tolerated",
        "A wrong model, still on the circle",
        f"computed torque on the circle (speed ≥ 1, no payload) with a mass error of at least "
        f"{_same_on_every_arm('model_error_pct'):g} % keeps the tool within "
        f"{_per_arm('computed_tool_mm', 'mm')}",
        model_error_tolerated,
    ),
    Challenge(
        "robust_and_quiet",
        "Robust without chattering",
        f"the robust law on the circle (speed ≥ 1) carrying an unknown payload of at least "
        f"{_per_arm('payload_kg', 'kg')} keeps the tool within "
        f"{_per_arm('robust_tool_mm', 'mm')}, and the chattering below "
        f"{_same_on_every_arm('robust_chattering'):g} N²·m²",
        robust_and_quiet,
    ),
    Challenge(
        "feedforward_pays",
        "What the model buys",
        f"on the circle at speed 2, with the comparison on, PD + gravity's tool error is more "
        f"than {_same_on_every_arm('lag_factor'):g}× computed torque's with the same Kp, Kd",
        feedforward_pays,
    ),
)
