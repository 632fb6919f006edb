# The wider suite (generated once from bench-free data; edit freely).
id: suite_03_move_the_green_cube_into_the_blue_bowl
experiment: suite
group: logical
instruction: Move the green cube into the blue bowl.
scenario: tabletop
time_budget: 40
randomize:
  green_cube:
    x: 0.03
    y: 0.02
    yaw: 0.8
start:
  x: 0.03
  y: 0.02
  z: 0.02
checks:
- name: goal
  kind: at
  object: green_cube
  relative_to: blue_bowl
  tolerance: 0.04
- kind: unmoved
  objects:
  - red_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - plate
  tolerance: 0.02
