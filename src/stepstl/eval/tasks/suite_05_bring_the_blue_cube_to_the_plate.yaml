# The wider suite (generated once from bench-free data; edit freely).
id: suite_05_bring_the_blue_cube_to_the_plate
experiment: suite
group: logical
instruction: Bring the blue cube to the plate.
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
  relative_to: plate
  tolerance: 0.05
- kind: unmoved
  objects:
  - red_cube
  - green_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  tolerance: 0.02
