# Identity: the red cube (of three cubes) into the white bowl (of two bowls); nothing else moves.
id: rq1_logical_red_in_white_bowl
experiment: rq1
group: logical
instruction: "Put the red cube in the white bowl."
scenario: tabletop
time_budget: 40
randomize: {red_cube: {x: 0.02, y: 0.02, yaw: 0.6}}
checks:
  - {name: in_bowl, kind: at, object: red_cube, relative_to: white_bowl, tolerance: 0.04}
  - {kind: unmoved, objects: [green_cube, blue_cube, pink_mug, blue_bowl, plate], tolerance: 0.02}
