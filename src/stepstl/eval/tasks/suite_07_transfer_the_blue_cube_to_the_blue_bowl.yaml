# The wider suite (generated once from bench-free data; edit freely).
id: suite_07_transfer_the_blue_cube_to_the_blue_bowl
experiment: suite
group: logical
instruction: Transfer the blue cube to the blue bowl.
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
  relative_to: blue_bowl
  tolerance: 0.04
- kind: unmoved
  objects:
  - red_cube
  - green_cube
  - pink_mug
  - white_bowl
  - plate
  tolerance: 0.02
