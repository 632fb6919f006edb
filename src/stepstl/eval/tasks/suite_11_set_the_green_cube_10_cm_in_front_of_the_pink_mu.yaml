# The wider suite (generated once from bench-free data; edit freely).
id: suite_11_set_the_green_cube_10_cm_in_front_of_the_pink_mu
experiment: suite
group: spatial
instruction: Set the green cube 10 cm in front of the pink mug.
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
  - 0.0
  - -0.1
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
