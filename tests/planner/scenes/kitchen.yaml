# Test scene for the formalizer corpus: a kitchen counter with boxes (category "box", not cube),
# one green block, a yellow mug, a paper towel roll, a bowl, a cutting board and a coffee maker
# (multi-word categories). metres; +x right of the robot, +y away from it, +z up.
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
  - name: red_box
    label: {category: box, color: red}
    role: manipulated
    geometry: {shape: box, size: [0.025, 0.025, 0.025]}
    pose: {position: [-0.18, 0.24, 0.025]}
  - name: blue_box
    label: {category: box, color: blue}
    role: manipulated
    geometry: {shape: box, size: [0.025, 0.025, 0.025]}
    pose: {position: [0.02, 0.22, 0.025]}
  - name: green_block
    label: {category: cube, color: green, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.02, 0.02, 0.02]}
    pose: {position: [0.14, 0.25, 0.02]}
  - name: yellow_mug
    label: {category: mug, color: yellow}
    role: manipulated
    geometry: {shape: cylinder, size: [0.035, 0.045]}
    pose: {position: [-0.05, 0.33, 0.045]}
  - name: paper_towel
    label: {category: paper towel, color: white}
    role: manipulated
    geometry: {shape: cylinder, size: [0.03, 0.06]}
    pose: {position: [0.22, 0.3, 0.06]}
  - name: white_bowl
    label: {category: bowl, color: white}
    role: support
    geometry: {shape: cylinder, size: [0.065, 0.025]}
    pose: {position: [0.05, 0.46, 0.025]}
  - name: cutting_board
    label: {category: cutting board, color: brown}
    role: support
    geometry: {shape: box, size: [0.08, 0.06, 0.008]}
    pose: {position: [-0.18, 0.45, 0.008]}
  - name: coffee_maker
    label: {category: coffee maker, color: black}
    role: obstacle
    geometry: {shape: cylinder, size: [0.05, 0.12]}
    pose: {position: [0.22, 0.47, 0.12]}
