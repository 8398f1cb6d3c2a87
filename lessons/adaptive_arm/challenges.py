"""The lesson's challenges, each checked on the run's metrics."""

from __future__ import annotations

from lab.lesson import Challenge
from lessons.adaptive_arm.metrics import Metrics
from lessons.adaptive_arm.model import Params

#: The payload estimate must be within this of the truth [%] ...
PAYLOAD_TOLERANCE_PCT = 10.0
#: ... with the second half's largest error below this [rad].
ERROR_BOUND_RAD = 1e-3
#: The adaptive law's RMS error must be below this fraction of computed torque's (same run).
BEAT_FACTOR = 0.5


def payload_learned(params: Params, metrics: Metrics) -> bool:
    truth = metrics.payload_true_kg
    return (
        params.controller == "slotine_li"
        and truth >= 0.5
        and abs(metrics.payload_estimate_kg - truth) <= PAYLOAD_TOLERANCE_PCT / 100 * truth
        and metrics.tracking.max_error_rad < ERROR_BOUND_RAD
    )


def beats_the_wrong_model(params: Params, metrics: Metrics) -> bool:
    compared = metrics.comparison
    if not ({"slotine_li", "computed_torque_wrong_model"} <= set(compared)):
        return False  # the comparison is off: nothing to beat
    adaptive = compared["slotine_li"].rms_error_rad
    fixed = compared["computed_torque_wrong_model"].rms_error_rad
    return params.initial_estimate_error_pct >= 20.0 and adaptive < BEAT_FACTOR * fixed


CHALLENGES: tuple[Challenge[Params, Metrics], ...] = (
    Challenge(
        "payload_learned",
        "Learn the payload",
        f"Slotine–Li carrying ≥ 0.5 kg: the payload estimate within {PAYLOAD_TOLERANCE_PCT:g} % "
        f"of the truth and the error below {1e3 * ERROR_BOUND_RAD:g} mrad over the second half",
        payload_learned,
    ),
    Challenge(
        "beats_the_wrong_model",
        "Adapt beats a wrong model",
        f"With the initial guess ≥ 20 % off and the comparison on: Slotine–Li's RMS error "
        f"below {BEAT_FACTOR:g}× computed torque's on the same run",
        beats_the_wrong_model,
    ),
)
