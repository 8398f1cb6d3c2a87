"""Simulation: MJCF models, the closed loop around a controller, traces and divergence."""

from lab.sim.assets import asset_path, load_model
from lab.sim.disturbances import Disturbance, PayloadChange, Push, SiteForce, TorqueStep
from lab.sim.divergence import Divergence, DivergenceLimits
from lab.sim.reference import Reference, StepReference
from lab.sim.simulation import Simulation, SimulationConfig, SimulationResult
from lab.sim.trace import Trace

__all__ = [
    "Disturbance",
    "Divergence",
    "DivergenceLimits",
    "PayloadChange",
    "Reference",
    "Push",
    "Simulation",
    "SimulationConfig",
    "SimulationResult",
    "SiteForce",
    "StepReference",
    "Trace",
    "TorqueStep",
    "asset_path",
    "load_model",
]
