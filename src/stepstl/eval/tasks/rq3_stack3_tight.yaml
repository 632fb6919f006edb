# RQ3 (the seed's stacking experiment): three cubes stacked with a tight failure margin: the
# monitor tolerates 1 cm of violation before it recalls (recall_threshold), so a first attempt
# whose approach is low can touch the stack before the recall comes. (With "keeping 1 cm above
# the other objects" added, seed 0 never knocked: the safe-height clause was violated while
# picking the blue cube and three recalls came within 1 s; see bench/README.md.) Ground truth: knocks (a cube displaced > 3 cm while nobody
# held it, stepstl.eval.oracle.knocks) and the final stack; up to 2 recalls (3 attempts).
id: rq3_stack3_tight
experiment: rq3
group: stacking
instruction: "Stack the green cube on the red cube and the blue cube on the green cube."
scenario: stack3
time_budget: 60
max_recalls: 2
recall_threshold: -0.01
checks:
  - {name: green_on_red, kind: at, object: green_cube, relative_to: red_cube, offset: [0.0, 0.0, 0.04], tolerance: 0.02}
  - {name: blue_on_green, kind: at, object: blue_cube, relative_to: green_cube, offset: [0.0, 0.0, 0.04], tolerance: 0.02}
