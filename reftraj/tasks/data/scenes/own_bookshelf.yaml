# Our own bookshelf scene (reftraj), written by benchmarks/make_own_tasks.py.
# A mounting table (top at z = 0, under the robot's base) and a two-column, three-row
# bookcase turned 20 deg about z, its front face 0.55 m from the base;
# cubes 0.42 m wide, 0.26 m high, 0.32 m deep, boards 0.02 m.
# Frame: the robot's base frame (z up). Poses list-style: position [x, y, z],
# orientation [x, y, z, w] (the robowflex / MotionBenchMaker style).
name: own_bookshelf
world:
  collision_objects:
    - id: table
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.5, 0.5, 0.6]}
      primitive_poses:
        - position: [0, 0, -0.3]
          orientation: [0, 0, 0, 1]
    - id: shelf_0
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.32, 0.9, 0.02]}
      primitive_poses:
        - position: [0.667181761, 0.242834302, -0.2]
          orientation: [0, 0, 0.173648178, 0.984807753]
    - id: shelf_1
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.32, 0.9, 0.02]}
      primitive_poses:
        - position: [0.667181761, 0.242834302, 0.08]
          orientation: [0, 0, 0.173648178, 0.984807753]
    - id: shelf_2
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.32, 0.9, 0.02]}
      primitive_poses:
        - position: [0.667181761, 0.242834302, 0.36]
          orientation: [0, 0, 0.173648178, 0.984807753]
    - id: shelf_3
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.32, 0.9, 0.02]}
      primitive_poses:
        - position: [0.667181761, 0.242834302, 0.64]
          orientation: [0, 0, 0.173648178, 0.984807753]
    - id: side_0
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.32, 0.02, 1.25]}
      primitive_poses:
        - position: [0.817670624, -0.170630451, 0.025]
          orientation: [0, 0, 0.173648178, 0.984807753]
    - id: side_1
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.32, 0.02, 1.25]}
      primitive_poses:
        - position: [0.667181761, 0.242834302, 0.025]
          orientation: [0, 0, 0.173648178, 0.984807753]
    - id: side_2
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.32, 0.02, 1.25]}
      primitive_poses:
        - position: [0.516692898, 0.656299055, 0.025]
          orientation: [0, 0, 0.173648178, 0.984807753]
    - id: back
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.02, 0.9, 1.25]}
      primitive_poses:
        - position: [0.826929506, 0.300977726, 0.025]
          orientation: [0, 0, 0.173648178, 0.984807753]
    - id: plinth
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.32, 0.9, 0.39]}
      primitive_poses:
        - position: [0.667181761, 0.242834302, -0.405]
          orientation: [0, 0, 0.173648178, 0.984807753]
