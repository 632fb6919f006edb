# The tabletop of the seed's RQ1 tasks: cubes to move, a pink mug to place relative to,
# a bowl and a plate as goal regions, and a stove region the arm must avoid.
name: tabletop
description: RQ1 tabletop - three cubes, a pink mug, a bowl, a plate and a stove to avoid
seed: 0
objects:
  - {name: stove, kind: stove, color: black, position: [-0.10, 0.42], randomize: {x: 0.01, y: 0.01}}
  - {name: pink_mug, kind: mug, color: pink, position: [0.06, 0.42], randomize: {x: 0.015, y: 0.015, yaw: 0.5}}
  - {name: plate, kind: plate, color: white, position: [0.24, 0.34], randomize: {x: 0.01, y: 0.01}}
  - {name: bowl, kind: bowl, color: white, position: [-0.27, 0.36], randomize: {x: 0.01, y: 0.01}}
  - {name: red_cube, kind: cube, color: red, position: [-0.14, 0.28], randomize: {x: 0.015, y: 0.015, yaw: 0.5}}
  - {name: blue_cube, kind: cube, color: blue, position: [-0.02, 0.26], randomize: {x: 0.015, y: 0.015, yaw: 0.5}}
  - {name: green_cube, kind: cube, color: green, position: [0.10, 0.27], randomize: {x: 0.015, y: 0.015, yaw: 0.5}}
