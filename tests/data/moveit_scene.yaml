# A MoveIt planning scene (moveit_msgs/PlanningScene as YAML) for the scene-loading tests.
# Poses are in the robot's world frame; the expected obstacle poses are worked out in
# tests/test_scene.py.
name: melfa_cell
robot_model_name: melfa_rv4frl
is_diff: false
world:
  collision_objects:
    # A table: one box primitive, the object pose lifts it, the primitive pose lowers it by
    # half its thickness so the top surface is at z = 0.4.
    - header: {frame_id: world}
      id: table
      pose:
        position: {x: 0.6, y: 0.0, z: 0.425}
        orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      primitives:
        - type: box
          dimensions: [0.8, 1.2, 0.05]
      primitive_poses:
        - position: {x: 0.0, y: 0.0, z: -0.025}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      operation: 0
    # A bottle: SolidPrimitive CYLINDER (3), dimensions are [height, radius].
    - header: {frame_id: world}
      id: bottle
      primitives:
        - type: 3
          dimensions: [0.3, 0.04]
      primitive_poses:
        - position: {x: 0.5, y: 0.3, z: 0.55}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      operation: 0
    # A ball: SPHERE, dimensions [radius]; no object pose (identity).
    - id: ball
      primitives:
        - type: sphere
          dimensions: [0.05]
      primitive_poses:
        - position: {x: 0.4, y: -0.2, z: 0.45}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
    # A bracket of two boxes; the object is turned 90 degrees about z, and the second
    # primitive is itself turned 90 degrees about x.
    - header: {frame_id: world}
      id: bracket
      pose:
        position: {x: 0.3, y: 0.5, z: 0.6}
        orientation: {x: 0.0, y: 0.0, z: 0.7071067811865476, w: 0.7071067811865476}
      primitives:
        - type: BOX
          dimensions: [0.2, 0.02, 0.1]
        - type: 1
          dimensions: [0.2, 0.1, 0.02]
      primitive_poses:
        - position: {x: 0.1, y: 0.0, z: 0.0}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
        - position: {x: 0.0, y: 0.0, z: 0.05}
          orientation: {x: 0.7071067811865476, y: 0.0, z: 0.0, w: 0.7071067811865476}
      operation: 0
    # Added, then removed by a later REMOVE entry: not in the loaded scene.
    - id: ghost
      primitives:
        - type: sphere
          dimensions: [0.1]
      primitive_poses:
        - position: {x: 0.0, y: 0.0, z: 1.0}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
    - id: ghost
      operation: 1
    # REMOVE of an object never added: ignored.
    - id: never_added
      operation: 1
  octomap:
    header: {frame_id: world}
    origin:
      position: {x: 0.0, y: 0.0, z: 0.0}
      orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
