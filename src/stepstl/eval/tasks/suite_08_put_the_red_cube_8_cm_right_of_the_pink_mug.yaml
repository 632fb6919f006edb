# The wider suite (generated once from bench-free data; edit freely).
id: suite_08_put_the_red_cube_8_cm_right_of_the_pink_mug
experiment: suite
group: spatial
instruction: Put the red cube 8 cm right of the pink mug.
scenario: tabletop
time_budget: 40
randomize:
  red_cube:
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
  object: red_cube
  relative_to: pink_mug
  offset:
  - 0.08
  - 0.0
  tolerance: 0.025
- kind: unmoved
  objects:
  - green_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  - plate
  tolerance: 0.02
