# The wider suite (generated once from bench-free data; edit freely).
id: suite_18_place_the_blue_cube_8_cm_to_the_left_of_the_pink
experiment: suite
group: logical+spatial
instruction: Place the blue cube 8 cm to the left of the pink mug, avoiding the stove.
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
  - -0.08
  - 0.0
  tolerance: 0.025
- kind: keep_out
  around: stove
  radius: 0.11
  height: 0.25
- kind: unmoved
  objects:
  - red_cube
  - green_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  - plate
  tolerance: 0.02
