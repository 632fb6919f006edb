# The wider suite (generated once from bench-free data; edit freely).
id: suite_06_lay_the_green_cube_onto_the_plate
experiment: suite
group: logical
instruction: Lay the green cube onto the plate.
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
  relative_to: plate
  tolerance: 0.05
- kind: unmoved
  objects:
  - red_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  tolerance: 0.02
