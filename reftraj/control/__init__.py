"""Controllers: everything that turns the simulator state into joint-velocity commands."""

from reftraj.control.controller import Controller
from reftraj.control.pid import PIDConfig, PIDTracker, PIDTuneConfig, TuneResult, tune_pid
from reftraj.control.player import TrajectoryPlayer

__all__ = [
    "Controller",
    "PIDConfig",
    "PIDTracker",
    "PIDTuneConfig",
    "TrajectoryPlayer",
    "TuneResult",
    "tune_pid",
]
