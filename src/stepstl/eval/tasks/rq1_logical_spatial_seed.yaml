# The seed's example without its window: metric placement plus the stove's exclusion zone.
id: rq1_logical_spatial_seed
experiment: rq1
group: logical+spatial
instruction: "Put the red cube 8 cm left of the pink mug while avoiding the stove."
scenario: tabletop
time_budget: 40
randomize: {red_cube: {x: 0.02, y: 0.02, yaw: 0.6}}
checks:
  - {name: placed, kind: at, object: red_cube, relative_to: pink_mug, offset: [-0.08, 0.0], tolerance: 0.025}
  - {kind: keep_out, around: stove, radius: 0.11, height: 0.25}
  - {kind: unmoved, objects: [pink_mug, green_cube, blue_cube], tolerance: 0.02}
