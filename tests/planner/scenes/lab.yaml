# Test scene for the third held-out split (corpus/heldout3.yaml): a lab bench with two blocks, a
# sponge, a cup, a dish and a scale to put things on, a tray (a goal region) and a burner the arm
# must avoid (an obstacle). metres; +x right of the robot, +y away from it, +z up.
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
entities:
  - name: red_block
    label: {category: cube, color: red}
    role: manipulated
    geometry: {shape: box, size: [0.02, 0.02, 0.02]}
    pose: {position: [-0.2, 0.25, 0.02]}
  - name: blue_block
    label: {category: cube, color: blue}
    role: manipulated
    geometry: {shape: box, size: [0.02, 0.02, 0.02]}
    pose: {position: [0.0, 0.2, 0.02]}
  - name: green_sponge
    label: {category: sponge, color: green}
    role: manipulated
    geometry: {shape: box, size: [0.03, 0.02, 0.015]}
    pose: {position: [0.2, 0.22, 0.015]}
  - name: white_cup
    label: {category: cup, color: white}
    role: manipulated
    geometry: {shape: cylinder, size: [0.03, 0.04]}
    pose: {position: [-0.08, 0.3, 0.04]}
  - name: tray
    label: {category: tray, color: grey}
    role: goal_region
    geometry: {shape: box, size: [0.08, 0.06, 0.012]}
    pose: {position: [0.18, 0.42, 0.012]}
  - name: dish
    label: {category: dish, color: white}
    role: support
    geometry: {shape: cylinder, size: [0.065, 0.008]}
    pose: {position: [-0.15, 0.45, 0.008]}
  - name: scale
    label: {category: scale, color: black}
    role: support
    geometry: {shape: box, size: [0.06, 0.06, 0.01]}
    pose: {position: [0.03, 0.47, 0.01]}
  - name: burner
    label: {category: burner, color: red}
    role: obstacle
    geometry: {shape: disc, size: [0.045]}
    pose: {position: [0.1, 0.33, 0.0]}
