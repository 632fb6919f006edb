# The wider suite (generated once from bench-free data; edit freely).
id: suite_19_move_the_red_cube_9_cm_behind_the_pink_mug_while
experiment: suite
group: logical+spatial
instruction: Move the red cube 9 cm behind the pink mug while staying away from the stove.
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
  - 0.0
  - 0.09
  tolerance: 0.025
- kind: keep_out
  around: stove
  radius: 0.11
  height: 0.25
- kind: unmoved
  objects:
  - green_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  - plate
  tolerance: 0.02
