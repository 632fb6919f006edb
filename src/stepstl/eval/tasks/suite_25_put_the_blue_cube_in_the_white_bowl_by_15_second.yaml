# The wider suite (generated once from bench-free data; edit freely).
id: suite_25_put_the_blue_cube_in_the_white_bowl_by_15_second
experiment: suite
group: temporal
instruction: Put the blue cube in the white bowl by 15 seconds.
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
  relative_to: white_bowl
  tolerance: 0.04
- kind: window
  check: goal
  start: 0
  end: 15
- kind: unmoved
  objects:
  - red_cube
  - green_cube
  - pink_mug
  - blue_bowl
  - plate
  tolerance: 0.02
