# Ground-truth layout: the tabletop with the cubes in another order (green left, blue in the
# middle, red right) and every pose randomized more widely. For bench/ground_truth.py.
name: gt_shuffle
description: the RQ1 tabletop with the cube row shuffled
seed: 0
objects:
  - {name: stove, kind: stove, color: black, position: [-0.22, 0.41], randomize: {x: 0.015, y: 0.015}}
  - {name: plate, kind: plate, color: white, size: [0.08, 0.006], position: [-0.05, 0.51], randomize: {x: 0.01, y: 0.005}}
  - {name: pink_mug, kind: mug, color: pink, position: [0.04, 0.37], randomize: {x: 0.01, y: 0.01, yaw: 3.14}}
  - {name: tray, kind: tray, color: grey, position: [0.24, 0.41], randomize: {x: 0.01, y: 0.01}}
  - {name: white_bowl, kind: bowl, color: white, position: [-0.27, 0.21], randomize: {x: 0.01, y: 0.01}}
  - {name: blue_bowl, kind: bowl, color: blue, size: [0.06, 0.025], position: [0.27, 0.21], randomize: {x: 0.01, y: 0.01}}
  - {name: red_cube, kind: cube, color: red, position: [0.10, 0.24], randomize: {x: 0.02, y: 0.02, yaw: 0.8}}
  - {name: green_cube, kind: cube, color: green, position: [-0.15, 0.24], randomize: {x: 0.02, y: 0.02, yaw: 0.8}}
  - {name: blue_cube, kind: cube, color: blue, position: [-0.03, 0.23], randomize: {x: 0.02, y: 0.02, yaw: 0.8}}
