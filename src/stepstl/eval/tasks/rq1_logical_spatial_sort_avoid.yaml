# Sorting by identity while keeping out of the stove: the green cube to the white bowl.
id: rq1_logical_spatial_sort_avoid
experiment: rq1
group: logical+spatial
instruction: "Put the green cube in the white bowl while avoiding the stove."
scenario: tabletop
time_budget: 40
randomize: {green_cube: {x: 0.02, y: 0.02, yaw: 0.6}}
checks:
  - {name: in_bowl, kind: at, object: green_cube, relative_to: white_bowl, tolerance: 0.04}
  - {kind: keep_out, around: stove, radius: 0.11, height: 0.25}
  - {kind: unmoved, objects: [red_cube, blue_cube, pink_mug], tolerance: 0.02}
