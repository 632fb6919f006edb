# The wider suite (generated once from bench-free data; edit freely).
id: suite_24_place_the_green_cube_on_the_plate_within_12_seco
experiment: suite
group: temporal
instruction: Place the green cube on the plate within 12 seconds.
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
- kind: window
  check: goal
  start: 0
  end: 12
- kind: unmoved
  objects:
  - red_cube
  - blue_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  tolerance: 0.02
