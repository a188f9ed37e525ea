"""Obstacle shapes, poses and the :class:`Scene` that holds them; scene files in and out.

A scene is an ordered set of named, static obstacles, each a :class:`Shape` placed by a
:class:`Pose` in the world (robot base) frame. Metres and radians inside; degrees only in files
a human types (``rpy_deg``), converted on reading.

Modules: :mod:`~reftraj.scene.shapes` (the shapes, :class:`Pose`, :class:`Obstacle`),
:mod:`~reftraj.scene.scene` (:class:`Scene`), :mod:`~reftraj.scene.formats` (scene files, by
suffix: :mod:`~reftraj.scene.formats.own` the own TOML format, :mod:`~reftraj.scene.formats.moveit`
MoveIt's PlanningScene YAML in MoveIt's and robowflex's styles, :mod:`~reftraj.scene.formats.rviz`
the ``.scene`` text format of MoveIt's RViz plugin), :mod:`~reftraj.scene.values` (checked
numbers and names).
"""

from reftraj.scene.scene import Scene
from reftraj.scene.shapes import Box, Capsule, Cylinder, Mesh, Obstacle, Pose, Shape, Sphere

__all__ = ["Box", "Capsule", "Cylinder", "Mesh", "Obstacle", "Pose", "Scene", "Shape", "Sphere"]
