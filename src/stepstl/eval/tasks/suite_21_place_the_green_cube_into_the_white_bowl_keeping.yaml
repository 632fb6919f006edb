# The wider suite (generated once from bench-free data; edit freely).
id: suite_21_place_the_green_cube_into_the_white_bowl_keeping
experiment: suite
group: logical+spatial
instruction: Place the green cube into the white bowl, keeping clear of the stove.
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
  relative_to: white_bowl
  tolerance: 0.04
- kind: keep_out
  around: stove
  radius: 0.11
  height: 0.25
- kind: unmoved
  objects:
  - red_cube
  - blue_cube
  - pink_mug
  - blue_bowl
  - plate
  tolerance: 0.02
