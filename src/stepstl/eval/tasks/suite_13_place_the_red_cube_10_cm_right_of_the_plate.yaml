# The wider suite (generated once from bench-free data; edit freely).
id: suite_13_place_the_red_cube_10_cm_right_of_the_plate
experiment: suite
group: spatial
instruction: Place the red cube 10 cm right of the plate.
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
  relative_to: plate
  offset:
  - 0.1
  - 0.0
  tolerance: 0.025
- kind: unmoved
  objects:
  - green_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  tolerance: 0.02
