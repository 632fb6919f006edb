# The wider suite (generated once from bench-free data; edit freely).
id: suite_04_set_the_red_cube_on_the_plate
experiment: suite
group: logical
instruction: Set the red cube on the plate.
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
  tolerance: 0.05
- kind: unmoved
  objects:
  - green_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  tolerance: 0.02
