# The wider suite (generated once from bench-free data; edit freely).
id: suite_15_place_the_blue_cube_on_the_plate_staying_away_fr
experiment: suite
group: spatial
instruction: Place the blue cube on the plate, staying away from the stove.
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
- kind: keep_out
  around: stove
  radius: 0.11
  height: 0.25
- kind: unmoved
  objects:
  - red_cube
  - green_cube
  - pink_mug
  - white_bowl
  - blue_bowl
  tolerance: 0.02
