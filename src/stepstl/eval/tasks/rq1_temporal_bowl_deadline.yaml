# A window given by two bounds.
id: rq1_temporal_bowl_deadline
experiment: rq1
group: temporal
instruction: "Put the red cube in the blue bowl no sooner than 4 seconds and no later than 10 seconds."
scenario: tabletop
time_budget: 40
randomize: {red_cube: {x: 0.02, y: 0.02, yaw: 0.6}}
checks:
  - {name: in_bowl, kind: at, object: red_cube, relative_to: blue_bowl, tolerance: 0.035}
  - {kind: window, check: in_bowl, start: 4, end: 10}
  - {kind: unmoved, objects: [green_cube, blue_cube, pink_mug], tolerance: 0.02}
