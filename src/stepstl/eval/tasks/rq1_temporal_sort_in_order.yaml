# Ordering and sorting: two cubes into their bowls, red first.
id: rq1_temporal_sort_in_order
experiment: rq1
group: temporal
instruction: "Put the red cube in the white bowl, then put the blue cube in the blue bowl."
scenario: tabletop
time_budget: 60
randomize: {red_cube: {x: 0.02, y: 0.02, yaw: 0.6}, blue_cube: {x: 0.02, y: 0.02, yaw: 0.6}}
checks:
  - {name: red_in_white, kind: at, object: red_cube, relative_to: white_bowl, tolerance: 0.04}
  - {name: blue_in_blue, kind: at, object: blue_cube, relative_to: blue_bowl, tolerance: 0.035}
  - {kind: order, checks: [red_in_white, blue_in_blue]}
  - {kind: unmoved, objects: [green_cube, pink_mug], tolerance: 0.02}
