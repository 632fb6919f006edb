# stepstl scene: the seed paper's tabletop.
# metres; +x right of the robot, +y away from the robot, +z up; robot base at the origin on the
# table top; positions are the centres of the objects' bounding volumes; dt in seconds.
platform:
  workspace_lo: [-0.45, 0.15, 0.0]
  workspace_hi: [0.45, 0.75, 0.5]
  table_height: 0.0
  dt: 0.02
  home: [0.0, 0.35, 0.3]
  max_speed: 0.25
  ee_radius: 0.02
  gripper_max_width: 0.08
entities:
  - name: red_cube
    label: {category: cube, color: red, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.025, 0.025, 0.025]}
    pose: {position: [-0.18, 0.38, 0.025]}
  - name: green_cube
    label: {category: cube, color: green, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.025, 0.025, 0.025]}
    pose: {position: [-0.05, 0.30, 0.025]}
  - name: blue_cube
    label: {category: cube, color: blue, size: small}
    role: manipulated
    geometry: {shape: box, size: [0.025, 0.025, 0.025]}
    pose: {position: [0.05, 0.30, 0.025]}
  - name: pink_mug
    label: {category: mug, color: pink}
    role: manipulated
    geometry: {shape: cylinder, size: [0.04, 0.05]}
    pose: {position: [0.16, 0.55, 0.05]}
  - name: white_bowl
    label: {category: bowl, color: white}
    role: support
    geometry: {shape: cylinder, size: [0.07, 0.03]}
    pose: {position: [-0.30, 0.55, 0.03]}
  - name: blue_bowl
    label: {category: bowl, color: blue}
    role: support
    geometry: {shape: cylinder, size: [0.06, 0.03]}
    pose: {position: [0.32, 0.40, 0.03]}
  - name: plate
    label: {category: plate, color: white, size: large}
    role: support
    geometry: {shape: cylinder, size: [0.09, 0.01]}
    pose: {position: [-0.05, 0.62, 0.01]}
  - name: stove
    label: {category: stove, color: black}
    role: obstacle
    geometry: {shape: disc, size: [0.05]}
    pose: {position: [-0.04, 0.47, 0.0]}
  - name: tray
    label: {category: tray, color: grey}
    role: goal_region
    geometry: {shape: box, size: [0.10, 0.07, 0.01]}
    pose: {position: [0.30, 0.66, 0.01]}
