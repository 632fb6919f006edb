# The wider suite (generated once from bench-free data; edit freely).
id: suite_28_put_the_blue_cube_8_cm_right_of_the_pink_mug_wit
experiment: suite
group: temporal
instruction: Put the blue cube 8 cm right of the pink mug within 15 seconds.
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
  - 0.08
  - 0.0
  tolerance: 0.025
- kind: window
  check: goal
  start: 0
  end: 15
- kind: unmoved
  objects:
  - red_cube
  - green_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  - plate
  tolerance: 0.02
