"""Time-parameterized trajectories."""

from reftraj.timing.ruckig import TimingConfig, TimingResult, time_parameterize
from reftraj.timing.trajectory import Trajectory

__all__ = ["TimingConfig", "TimingResult", "Trajectory", "time_parameterize"]
