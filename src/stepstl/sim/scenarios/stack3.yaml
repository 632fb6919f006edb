# RQ3: three cubes to stack (red at the bottom, then green, then blue).
name: stack3
description: RQ3 - three cubes to stack
seed: 0
objects:
  - {name: red_cube, kind: cube, color: red, position: [0.0, 0.36], randomize: {x: 0.04, y: 0.03, yaw: 0.7}}
  - {name: green_cube, kind: cube, color: green, position: [-0.13, 0.28], randomize: {x: 0.03, y: 0.03, yaw: 0.7}}
  - {name: blue_cube, kind: cube, color: blue, position: [0.13, 0.28], randomize: {x: 0.03, y: 0.03, yaw: 0.7}}
