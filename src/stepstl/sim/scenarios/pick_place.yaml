# One cube to pick and a plate to put it on.
name: pick_place
description: one cube and a plate as the goal
seed: 0
objects:
  - {name: red_cube, kind: cube, color: red, position: [-0.08, 0.30], randomize: {x: 0.04, y: 0.03, yaw: 0.7}}
  - {name: plate, kind: plate, color: white, position: [0.12, 0.38], randomize: {x: 0.03, y: 0.03}}
