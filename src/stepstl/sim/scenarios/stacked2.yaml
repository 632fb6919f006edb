# A ready-made two-cube stack and a third cube: used to check that a low approach knocks it over.
name: stacked2
description: a two-cube stack and a loose cube
seed: 0
objects:
  - {name: red_cube, kind: cube, color: red, position: [0.0, 0.36], randomize: {x: 0.01, y: 0.01, yaw: 0.3}}
  - {name: green_cube, kind: cube, color: green, rests_on: red_cube}
  - {name: blue_cube, kind: cube, color: blue, position: [0.13, 0.28], randomize: {x: 0.02, y: 0.02, yaw: 0.5}}
