# Identity by colour: the blue cube into the blue bowl, not the white one.
id: rq1_logical_blue_in_blue_bowl
experiment: rq1
group: logical
instruction: "Put the blue cube in the blue bowl."
scenario: tabletop
time_budget: 40
randomize: {blue_cube: {x: 0.02, y: 0.02, yaw: 0.6}}
checks:
  - {name: in_bowl, kind: at, object: blue_cube, relative_to: blue_bowl, tolerance: 0.035}
  - {kind: unmoved, objects: [red_cube, green_cube, pink_mug, white_bowl, plate], tolerance: 0.02}
