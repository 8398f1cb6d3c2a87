"""The lesson's challenges, checked on the simulation: a wrong model tolerated by computed
torque, a payload absorbed by the robust term without chattering, and what the model buys over
PD + gravity at speed 2 (the comparison). Checks are module-level functions of the thresholds
(a lesson is pickled into the server's render process by reference)."""

from __future__ import annotations

import dataclasses
import functools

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


def on_circle(params: Params) -> bool:
    return params.trajectory == "circle" and params.speed >= 1.0


def model_error_tolerated(t: Thresholds, params: Params, metrics: Metrics) -> bool:
    return (
        on_circle(params)
        and params.controller == "computed_torque"
        and params.payload_kg == 0
        and abs(params.mass_error_pct) >= t.model_error_pct
        and metrics.tracking.max_tool_error_m < t.computed_tool_mm / 1e3
    )


def robust_and_quiet(t: Thresholds, params: Params, metrics: Metrics) -> bool:
    return (
        on_circle(params)
        and params.controller == "robust"
        and params.payload_kg >= t.payload_kg
        and metrics.tracking.max_tool_error_m < t.robust_tool_mm / 1e3
        and metrics.tracking.chattering < t.robust_chattering
    )


def feedforward_pays(t: Thresholds, params: Params, metrics: Metrics) -> bool:
    compared = metrics.comparison
    if not ({"pd_gravity", "computed_torque"} <= set(compared)):
        return False
    pd, ct = compared["pd_gravity"], compared["computed_torque"]
    return (
        params.trajectory == "circle"
        and params.speed >= 2.0
        and pd.max_tool_error_m > t.lag_factor * ct.max_tool_error_m
    )


def make_challenges(t: Thresholds) -> tuple[Challenge[Params, Metrics], ...]:
    """The three challenges with one arm's thresholds."""
    return (
        Challenge(
            "model_error_tolerated",
            "A wrong model, still on the circle",
            f"computed torque on the circle (speed ≥ 1, no payload) with a mass error of at "
            f"least {t.model_error_pct:g} % keeps the tool within {t.computed_tool_mm:g} mm",
            functools.partial(model_error_tolerated, t),
        ),
        Challenge(
            "robust_and_quiet",
            "Robust without chattering",
            f"the robust law on the circle (speed ≥ 1) carrying an unknown payload of at least "
            f"{t.payload_kg:g} kg keeps the tool within {t.robust_tool_mm:g} mm and the "
            f"chattering below {t.robust_chattering:g} N²·m²",
            functools.partial(robust_and_quiet, t),
        ),
        Challenge(
            "feedforward_pays",
            "What the model buys",
            f"on the circle at speed 2, with the comparison on, PD + gravity's tool error is more "
            f"than {t.lag_factor:g}× computed torque's with the same Kp, Kd",
            functools.partial(feedforward_pays, t),
        ),
    )
