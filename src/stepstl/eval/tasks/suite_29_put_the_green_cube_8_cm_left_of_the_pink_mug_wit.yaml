# The wider suite (generated once from bench-free data; edit freely).
id: suite_29_put_the_green_cube_8_cm_left_of_the_pink_mug_wit
experiment: suite
group: temporal
instruction: Put the green cube 8 cm left of the pink mug within 15 seconds while avoiding the stove.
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
  - -0.08
  - 0.0
  tolerance: 0.025
- kind: window
  check: goal
  start: 0
  end: 15
- kind: keep_out
  around: stove
  radius: 0.11
  height: 0.25
- kind: unmoved
  objects:
  - red_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  - plate
  tolerance: 0.02
