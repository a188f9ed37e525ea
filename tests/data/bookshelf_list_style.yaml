# A bookshelf in the robowflex / MotionBenchMaker style: poses as lists, position [x, y, z] and
# orientation [x, y, z, w]; each board one collision object with one primitive placed by its
# primitive pose (no object pose), except the shelf boards, which are one object of three
# primitives under an object pose turned 30 degrees about z. tests/test_scene_formats.py
# works out the expected obstacle poses.
fixed_frame_transforms:
  - header:
      frame_id: world
    child_frame_id: shelf_frame
    transform:
      translation: [0.8, 0.0, 0.0]
      rotation: [0.0, 0.0, 0.25881904510252074, 0.9659258262890683]
name: bookshelf
robot_model_name: ur5
world:
  collision_objects:
    - header:
        frame_id: world
      id: table
      primitives:
        - type: box
          dimensions: [0.6, 0.6, 0.02]
      primitive_poses:
        - position: [0.0, 0.0, -0.01]
          orientation: [0.0, 0.0, 0.0, 1.0]
    - header:
        frame_id: shelf_frame
      id: side_left
      primitives:
        - type: box
          dimensions: [0.3, 0.02, 1.2]
      primitive_poses:
        - position: [0.0, 0.4, 0.6]
          orientation: [0.0, 0.0, 0.0, 1.0]
    - header:
        frame_id: shelf_frame
      id: side_right
      primitives:
        - type: box
          dimensions: [0.3, 0.02, 1.2]
      primitive_poses:
        - position: [0.0, -0.4, 0.6]
          orientation: [0.0, 0.0, 0.0, 1.0]
    - header:
        frame_id: /shelf_frame
      id: back
      primitives:
        - type: box
          dimensions: [0.02, 0.8, 1.2]
      primitive_poses:
        - position: [0.15, 0.0, 0.6]
          orientation: [0.0, 0.0, 0.0, 1.0]
    - header:
        frame_id: shelf_frame
      id: boards
      pose:
        position: [0.0, 0.0, 0.0]
        orientation: [0.0, 0.0, 0.0, 1.0]
      primitives:
        - type: box
          dimensions: [0.3, 0.8, 0.02]
        - type: box
          dimensions: [0.3, 0.8, 0.02]
        - type: box
          dimensions: [0.3, 0.8, 0.02]
      primitive_poses:
        - position: [0.0, 0.0, 0.3]
          orientation: [0.0, 0.0, 0.0, 1.0]
        - position: [0.0, 0.0, 0.7]
          orientation: [0.0, 0.0, 0.0, 1.0]
        - position: [0.0, 0.0, 1.19]
          orientation: [0.0, 0.0, 0.0, 1.0]
    - header:
        frame_id: shelf_frame
      id: book
      primitives:
        - type: cylinder
          dimensions: [0.2, 0.03]
      primitive_poses:
        # lying on the lowest board, its axis along y: turned 90 degrees about x
        - position: [0.0, 0.1, 0.34]
          orientation: [0.7071067811865476, 0.0, 0.0, 0.7071067811865476]
