# The seed's full example: a bounded-time response (placed between 5 and 8 s on the sim clock)
# with metric placement and the stove's exclusion zone.
id: rq1_temporal_seed_window
experiment: rq1
group: temporal
instruction: "Within 5 to 8 seconds, put the red cube 8 cm left of the pink mug while avoiding the stove."
scenario: tabletop
time_budget: 40
randomize: {red_cube: {x: 0.02, y: 0.02, yaw: 0.6}}
checks:
  - {name: placed, kind: at, object: red_cube, relative_to: pink_mug, offset: [-0.08, 0.0], tolerance: 0.025}
  - {kind: window, check: placed, start: 5, end: 8}
  - {kind: keep_out, around: stove, radius: 0.11, height: 0.25}
  - {kind: unmoved, objects: [pink_mug, green_cube, blue_cube], tolerance: 0.02}
