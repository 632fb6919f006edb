# Test scene for the second held-out split (corpus/heldout2.yaml): an office desk with two cups,
# three blocks of different sizes, a green plate, a basket, a bin (a goal region) and a desk lamp
# the arm must not hit (an obstacle). metres; +x right of the robot, +y away from it, +z up.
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
  - name: red_cup
    label: {category: cup, color: red}
    role: manipulated
    geometry: {shape: cylinder, size: [0.035, 0.045]}
    pose: {position: [-0.12, 0.25, 0.045]}
  - name: blue_cup
    label: {category: cup, color: blue}
    role: manipulated
    geometry: {shape: cylinder, size: [0.035, 0.045]}
    pose: {position: [0.14, 0.27, 0.045]}
  - name: yellow_block
    label: {category: cube, color: yellow, size: large}
    role: manipulated
    geometry: {shape: box, size: [0.025, 0.025, 0.025]}
    pose: {position: [-0.02, 0.21, 0.025]}
  - name: orange_block
    label: {category: cube, color: orange}
    role: manipulated
    geometry: {shape: box, size: [0.02, 0.02, 0.02]}
    pose: {position: [0.05, 0.22, 0.02]}
  - name: purple_block
    label: {category: cube, color: purple, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.015, 0.015, 0.015]}
    pose: {position: [-0.24, 0.22, 0.015]}
  - name: green_plate
    label: {category: plate, color: green}
    role: support
    geometry: {shape: cylinder, size: [0.075, 0.006]}
    pose: {position: [0.19, 0.45, 0.006]}
  - name: basket
    label: {category: basket, color: brown}
    role: support
    geometry: {shape: cylinder, size: [0.07, 0.03]}
    pose: {position: [0.0, 0.47, 0.03]}
  - name: bin
    label: {category: bin, color: grey}
    role: goal_region
    geometry: {shape: box, size: [0.08, 0.06, 0.015]}
    pose: {position: [-0.19, 0.45, 0.015]}
  - name: lamp
    label: {category: lamp, color: black}
    role: obstacle
    geometry: {shape: cylinder, size: [0.04, 0.15]}
    pose: {position: [-0.1, 0.34, 0.15]}
