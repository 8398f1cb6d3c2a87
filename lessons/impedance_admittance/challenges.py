"""The challenges of :mod:`lessons.impedance_admittance`: numeric goals checked on the sim."""

from __future__ import annotations

from lab.lesson import Challenge
from lessons.impedance_admittance.model import Metrics, Params


def _gentle_touch(params: Params, metrics: Metrics) -> bool:
    return (
        params.environment == "wall"
        and params.wall_stiffness_n_m >= 3.0e4
        and params.contact_force_n >= 5.0
        and metrics.contact_behaviour == "stable"
        and metrics.contact_overshoot_pct < 50.0
        and metrics.contact_settling_time_s < 0.5
    )


def _stiff_admittance(params: Params, metrics: Metrics) -> bool:
    return (
        params.controller == "admittance"
        and params.environment == "wall"
        and params.wall_stiffness_n_m >= 1.0e5
        and params.contact_force_n >= 5.0
        and metrics.contact_behaviour == "stable"
    )


def _precise_despite_friction(params: Params, metrics: Metrics) -> bool:
    return params.joint_friction_nm >= 0.5 and metrics.free_rest_error_mm < 0.5


def _as_designed(params: Params, metrics: Metrics) -> bool:
    # Relative errors written without a division: K_d or B_d may be set to 0 (never "as
    # designed", but no crash either); NaN (nothing measured) fails the comparisons.
    stiffness = params.stiffness_x_n_m
    ratio = metrics.expected_damping_ratio
    return (
        params.push_force_n >= 5.0
        and abs(metrics.measured_stiffness_n_m - stiffness) < 0.05 * stiffness
        and abs(metrics.measured_damping_ratio - ratio) < 0.15 * ratio
    )


CHALLENGES = (
    Challenge(
        "gentle_touch",
        "Gentle touch",
        "on a wall ≥ 3·10⁴ N/m with a contact force ≥ 5 N: stable, overshoot < 50 %, settled "
        "(±5 %) < 0.5 s after the first touch",
        _gentle_touch,
    ),
    Challenge(
        "stiff_admittance",
        "Admittance on a stiff wall",
        "admittance control on a wall ≥ 10⁵ N/m with a contact force ≥ 5 N, and no chatter: the "
        "force steady within 5 % and contact never lost in the last 0.3 s",
        _stiff_admittance,
    ),
    Challenge(
        "precise_despite_friction",
        "Precise despite friction",
        "joint friction ≥ 0.5 N·m and the tip within 0.5 mm of x_d at rest after the free move",
        _precise_despite_friction,
    ),
    Challenge(
        "as_designed",
        "As designed",
        "a push ≥ 5 N measures the stiffness within 5 % of K_d and the damping ratio within 15 % of "
        "B_d / (2 √(K_d M))",
        _as_designed,
    ),
)
