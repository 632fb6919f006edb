# The wider suite (generated once from bench-free data; edit freely).
id: suite_23_put_the_red_cube_in_the_blue_bowl_within_15_seco
experiment: suite
group: temporal
instruction: Put the red cube in the blue bowl within 15 seconds.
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
  relative_to: blue_bowl
  tolerance: 0.04
- kind: window
  check: goal
  start: 0
  end: 15
- kind: unmoved
  objects:
  - green_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - plate
  tolerance: 0.02
