# Metric placement relative to an object.
id: rq1_spatial_left_of_mug
experiment: rq1
group: spatial
instruction: "Put the red cube 8 cm left of the pink mug."
scenario: tabletop
time_budget: 40
randomize: {red_cube: {x: 0.02, y: 0.02, yaw: 0.6}}
checks:
  - {name: placed, kind: at, object: red_cube, relative_to: pink_mug, offset: [-0.08, 0.0], tolerance: 0.025}
  - {kind: unmoved, objects: [pink_mug, green_cube, blue_cube], tolerance: 0.02}
