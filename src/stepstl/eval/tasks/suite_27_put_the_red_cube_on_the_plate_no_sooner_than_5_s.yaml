# The wider suite (generated once from bench-free data; edit freely).
id: suite_27_put_the_red_cube_on_the_plate_no_sooner_than_5_s
experiment: suite
group: temporal
instruction: Put the red cube on the plate no sooner than 5 seconds and no later than 15 seconds.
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
- kind: window
  check: goal
  start: 5
  end: 15
- kind: unmoved
  objects:
  - green_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  tolerance: 0.02
