# The wider suite (generated once from bench-free data; edit freely).
id: suite_09_place_the_green_cube_9_cm_to_the_left_of_the_pin
experiment: suite
group: spatial
instruction: Place the green cube 9 cm to the left of the pink mug.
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
  relative_to: pink_mug
  offset:
  - -0.09
  - 0.0
  tolerance: 0.025
- kind: unmoved
  objects:
  - red_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  - plate
  tolerance: 0.02
