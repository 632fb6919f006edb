# stepstl scene: the seed paper's tabletop, as the simulator lays it out (its 'tabletop'
# scenario, nominal poses; tests/sim/test_world_scene.py keeps the two in step).
# metres; +x right of the robot, +y away from the robot, +z up; robot base at the origin on the
# table top; positions are the centres of the objects' bounding volumes; dt in seconds.
platform:
  workspace_lo: [-0.3, 0.15, 0.0]
  workspace_hi: [0.3, 0.55, 0.3]
  table_height: 0.0
  dt: 0.02
  home: [0.0, 0.17, 0.28]
  max_speed: 0.3
  ee_radius: 0.062
  gripper_max_width: 0.084
  finger_depth: 0.022
  # tool-down reach: [tcp height, radius from the base in the table plane] (sim/env.py ARM_REACH)
  base: [0.0, 0.0, 0.0]
  reach: [[0.0, 0.555], [0.05, 0.55], [0.1, 0.54], [0.15, 0.525], [0.2, 0.505], [0.25, 0.475], [0.3, 0.435]]
entities:
  - name: red_cube
    label: {category: cube, color: red, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.02, 0.02, 0.02]}
    pose: {position: [-0.15, 0.24, 0.02]}
  - name: green_cube
    label: {category: cube, color: green, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.02, 0.02, 0.02]}
    pose: {position: [-0.03, 0.23, 0.02]}
  - name: blue_cube
    label: {category: cube, color: blue, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.02, 0.02, 0.02]}
    pose: {position: [0.09, 0.24, 0.02]}
  - name: pink_mug
    label: {category: mug, color: pink}
    role: manipulated
    geometry: {shape: cylinder, size: [0.04, 0.045]}
    pose: {position: [0.03, 0.37, 0.045]}
  - name: white_bowl
    label: {category: bowl, color: white}
    role: support
    geometry: {shape: cylinder, size: [0.07, 0.025]}
    pose: {position: [-0.28, 0.21, 0.025]}
  - name: blue_bowl
    label: {category: bowl, color: blue}
    role: support
    geometry: {shape: cylinder, size: [0.06, 0.025]}
    pose: {position: [0.28, 0.2, 0.025]}
  - name: plate
    label: {category: plate, color: white, size: large}
    role: support
    geometry: {shape: cylinder, size: [0.08, 0.006]}
    pose: {position: [-0.06, 0.51, 0.006]}
  - name: stove
    label: {category: stove, color: black}
    role: obstacle
    geometry: {shape: disc, size: [0.05]}
    pose: {position: [-0.22, 0.4, 0.0]}
  - name: tray
    label: {category: tray, color: grey}
    role: goal_region
    geometry: {shape: box, size: [0.09, 0.065, 0.012]}
    pose: {position: [0.24, 0.41, 0.012]}
