"""Controllers: pure, discrete-time, called once per control period."""

from lab.controllers.admittance import AdmittanceController
from lab.controllers.base import (
    Command,
    Controller,
    Observation,
    Signal,
    Terms,
    declared_signals,
)
from lab.controllers.computed_torque import (
    ComputedTorque,
    PdFeedforward,
    PdGravity,
    RobustComputedTorque,
    RobustGains,
    TrackingGains,
    critically_damped_kd,
)
from lab.controllers.gravity import GravityCompensatedPid, GravityModel, OperatingPointPid
from lab.controllers.impedance import CartesianImpedance, ImpedanceController
from lab.controllers.pid import AntiWindup, Pid, PidGains, PidOptions

__all__ = [
    "AdmittanceController",
    "AntiWindup",
    "CartesianImpedance",
    "Command",
    "ComputedTorque",
    "Controller",
    "GravityCompensatedPid",
    "GravityModel",
    "ImpedanceController",
    "Observation",
    "OperatingPointPid",
    "PdFeedforward",
    "PdGravity",
    "Pid",
    "PidGains",
    "PidOptions",
    "RobustComputedTorque",
    "RobustGains",
    "Signal",
    "Terms",
    "TrackingGains",
    "critically_damped_kd",
    "declared_signals",
]
