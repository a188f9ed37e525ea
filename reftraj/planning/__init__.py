"""Joint-space paths and the planners that produce them."""

from reftraj.planning.path import Path

__all__ = ["Path"]
