"""Joint-space paths and the planners that produce them."""

from reftraj.planning.path import Path
from reftraj.planning.reference import Reference, ReferenceConfig, plan_reference
from reftraj.planning.rrt import PlanResult, RRTConfig, plan
from reftraj.planning.shortcut import ShortcutConfig, shortcut

__all__ = [
    "Path",
    "PlanResult",
    "RRTConfig",
    "Reference",
    "ReferenceConfig",
    "ShortcutConfig",
    "plan",
    "plan_reference",
    "shortcut",
]
