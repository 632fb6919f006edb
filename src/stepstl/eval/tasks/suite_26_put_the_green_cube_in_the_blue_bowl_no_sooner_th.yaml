# The wider suite (generated once from bench-free data; edit freely).
id: suite_26_put_the_green_cube_in_the_blue_bowl_no_sooner_th
experiment: suite
group: temporal
instruction: Put the green cube in the blue bowl no sooner than 4 seconds and no later than 12 seconds.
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
  relative_to: blue_bowl
  tolerance: 0.04
- kind: window
  check: goal
  start: 4
  end: 12
- kind: unmoved
  objects:
  - red_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - plate
  tolerance: 0.02
