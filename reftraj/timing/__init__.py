"""Time-parameterized trajectories."""

from reftraj.timing.trajectory import Trajectory

__all__ = ["Trajectory"]
