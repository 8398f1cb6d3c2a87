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
from lab.controllers.gravity import GravityCompensatedPid, GravityModel, OperatingPointPid
from lab.controllers.impedance import CartesianImpedance, ImpedanceController
from lab.controllers.pid import AntiWindup, Pid, PidGains, PidOptions

__all__ = [
    "AdmittanceController",
    "AntiWindup",
    "CartesianImpedance",
    "Command",
    "Controller",
    "GravityCompensatedPid",
    "GravityModel",
    "ImpedanceController",
    "Observation",
    "OperatingPointPid",
    "Pid",
    "PidGains",
    "PidOptions",
    "Signal",
    "Terms",
    "declared_signals",
]
