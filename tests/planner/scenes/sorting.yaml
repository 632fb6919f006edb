# Test scene for the rule-based planner: four cubes, coloured containers (two bowls of different
# sizes, a blue plate), two white mugs of different sizes (no size labels), a stove.
# metres; +x right of the robot, +y away from it, +z up.
platform:
  workspace_lo: [-0.3, 0.15, 0.0]
  workspace_hi: [0.3, 0.55, 0.3]
  table_height: 0.0
  dt: 0.02
  home: [0.0, 0.17, 0.28]
  max_speed: 0.3
  ee_radius: 0.062
  gripper_max_width: 0.084
entities:
  - name: red_cube
    label: {category: cube, color: red, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.02, 0.02, 0.02]}
    pose: {position: [-0.2, 0.22, 0.02]}
  - name: green_cube
    label: {category: cube, color: green, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.02, 0.02, 0.02]}
    pose: {position: [-0.1, 0.22, 0.02]}
  - name: blue_cube
    label: {category: cube, color: blue, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.02, 0.02, 0.02]}
    pose: {position: [0.0, 0.22, 0.02]}
  - name: yellow_cube
    label: {category: cube, color: yellow, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.02, 0.02, 0.02]}
    pose: {position: [0.1, 0.2, 0.02]}
  - name: red_bowl
    label: {category: bowl, color: red}
    role: support
    geometry: {shape: cylinder, size: [0.06, 0.025]}
    pose: {position: [-0.22, 0.42, 0.025]}
  - name: green_bowl
    label: {category: bowl, color: green}
    role: support
    geometry: {shape: cylinder, size: [0.075, 0.025]}
    pose: {position: [-0.02, 0.46, 0.025]}
  - name: blue_plate
    label: {category: plate, color: blue}
    role: support
    geometry: {shape: cylinder, size: [0.07, 0.006]}
    pose: {position: [0.2, 0.45, 0.006]}
  - name: small_mug
    label: {category: mug, color: white}
    role: manipulated
    geometry: {shape: cylinder, size: [0.03, 0.04]}
    pose: {position: [0.17, 0.28, 0.04]}
  - name: big_mug
    label: {category: mug, color: white}
    role: manipulated
    geometry: {shape: cylinder, size: [0.045, 0.055]}
    pose: {position: [0.26, 0.25, 0.055]}
  - name: stove
    label: {category: stove, color: black}
    role: obstacle
    geometry: {shape: disc, size: [0.04]}
    pose: {position: [0.1, 0.33, 0.0]}
