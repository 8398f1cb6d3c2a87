"""The computed-torque lesson live: the scope on the picked joint, the buttons that pick the
payload up and drop it, and the payload drawn at the tool while it is carried."""

from __future__ import annotations

import functools

import numpy as np

from lab.lesson import LiveAction, LiveScope, SceneMarker, ScopeSeries
from lab.sim.simulation import Simulation
from lessons.computed_torque.model import Params, arm_of, scope_joint_index

# -- the live scope --------------------------------------------------------------------------------


def sample_joint(joint: int, simulation: Simulation) -> tuple[float, ...]:
    """The live scope's values: ``joint``'s error [mrad] and torque [N·m]."""
    q = simulation.data.qpos[simulation.qpos_index]
    q_ref = simulation.reference.position_rad(simulation.time_s)
    return (1e3 * float(q_ref[joint] - q[joint]), float(simulation.tau_nm[joint]))


@functools.cache
def make_scope(joint: int) -> LiveScope:
    """The live scope on one joint (0-based; one scope per joint, so that an unchanged choice
    gives the same scope; module-level functions: a lesson pickles by reference)."""
    return LiveScope(
        series=(
            ScopeSeries(f"e{joint + 1} [mrad]", "left", "#ff7f0e"),
            ScopeSeries(f"τ{joint + 1} [N·m]", "right", "#111111"),
        ),
        sample=functools.partial(sample_joint, joint),
        left_label=f"joint {joint + 1} error [mrad]",
        right_label="torque [N·m]",
        left_min_span=2.0,
    )


def scope_of(params: Params) -> LiveScope:
    """The scope on the picked joint (``scope_joint``) of the chosen arm."""
    return make_scope(scope_joint_index(arm_of(params), params))


# -- the payload: buttons and the ball drawn at the tool -------------------------------------------

#: The payload is drawn as a ball of steel of its mass [kg/m³] (1 kg: 31 mm in radius, 3 kg: 45 mm).
PAYLOAD_DENSITY_KG_M3 = 7850.0
#: The site the payload sits at (``lab.dynamics.with_payload``'s default).
TOOL_SITE = "ee"


def payload_radius_m(payload_kg: float) -> float:
    """The radius of a steel ball of ``payload_kg`` [m]: (3 m / 4πρ)^(1/3)."""
    return float((3.0 * payload_kg / (4.0 * np.pi * PAYLOAD_DENSITY_KG_M3)) ** (1.0 / 3.0))


def carried_kg(simulation: Simulation) -> float:
    """The payload the plant carries now [kg]: its tool body's mass over the nominal one's."""
    body = int(simulation.model.site_bodyid[simulation.model.site(TOOL_SITE).id])
    return float(simulation.model.body_mass[body] - simulation.nominal_model.body_mass[body])


def payload_marker(simulation: Simulation) -> tuple[SceneMarker, ...]:
    """The payload as a ball at the tool point while it is carried (nothing without one)."""
    payload_kg = carried_kg(simulation)
    if payload_kg < 1e-9:
        return ()
    tool = simulation.data.site(TOOL_SITE).xpos
    return (SceneMarker("payload", tool.copy(), payload_radius_m(payload_kg), (70, 70, 80)),)


def holding(payload_kg: float, params: Params) -> dict[str, float]:
    """A live action's change: the tool holds ``payload_kg`` from now (0: drops it)."""
    return {"payload_kg": payload_kg}


def payload_actions(payloads_kg: tuple[float, ...]) -> tuple[LiveAction[Params], ...]:
    """The live buttons that pick up each payload mid-run, and drop it again."""
    return (
        *(
            LiveAction(
                f"Pick up {kg:g} kg",
                functools.partial(holding, kg),
                f"The tool holds {kg:g} kg now; no controller's model knows it.",
            )
            for kg in payloads_kg
        ),
        LiveAction("Drop it", functools.partial(holding, 0.0), "The payload is dropped."),
    )
