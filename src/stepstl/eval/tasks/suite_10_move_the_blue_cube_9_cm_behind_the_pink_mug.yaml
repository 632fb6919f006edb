# The wider suite (generated once from bench-free data; edit freely).
id: suite_10_move_the_blue_cube_9_cm_behind_the_pink_mug
experiment: suite
group: spatial
instruction: Move the blue cube 9 cm behind the pink mug.
scenario: tabletop
time_budget: 40
randomize:
  blue_cube:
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
  object: blue_cube
  relative_to: pink_mug
  offset:
  - 0.0
  - 0.09
  tolerance: 0.025
- kind: unmoved
  objects:
  - red_cube
  - green_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  - plate
  tolerance: 0.02
