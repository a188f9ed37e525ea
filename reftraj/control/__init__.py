"""Controllers: everything that turns the simulator state into joint-velocity commands."""

from reftraj.control.controller import Controller
from reftraj.control.finisher import FinishResult, Handover, RestPlanner, finish, ruckig_to_rest
from reftraj.control.pid import PIDConfig, PIDTracker
from reftraj.control.player import TrajectoryPlayer
from reftraj.control.pursuit import PathPursuit

__all__ = [
    "Controller",
    "FinishResult",
    "Handover",
    "PIDConfig",
    "PIDTracker",
    "PathPursuit",
    "RestPlanner",
    "TrajectoryPlayer",
    "finish",
    "ruckig_to_rest",
]
