# Ground-truth layout: the tabletop mirrored left-right (stove and tray swap sides with the
# bowls, the cube row reversed), cubes randomized a little more. For bench/ground_truth.py.
name: gt_mirror
description: the RQ1 tabletop mirrored in x
seed: 0
objects:
  - {name: stove, kind: stove, color: black, position: [0.22, 0.40], randomize: {x: 0.01, y: 0.01}}
  - {name: plate, kind: plate, color: white, size: [0.08, 0.006], position: [0.06, 0.51], randomize: {x: 0.005, y: 0.005}}
  - {name: pink_mug, kind: mug, color: pink, position: [-0.03, 0.37], randomize: {x: 0.01, y: 0.01, yaw: 3.14}}
  - {name: tray, kind: tray, color: grey, position: [-0.24, 0.41], randomize: {x: 0.005, y: 0.005}}
  - {name: white_bowl, kind: bowl, color: white, position: [0.28, 0.21], randomize: {x: 0.01, y: 0.01}}
  - {name: blue_bowl, kind: bowl, color: blue, size: [0.06, 0.025], position: [-0.28, 0.20], randomize: {x: 0.01, y: 0.01}}
  - {name: red_cube, kind: cube, color: red, position: [0.15, 0.24], randomize: {x: 0.02, y: 0.02, yaw: 0.8}}
  - {name: green_cube, kind: cube, color: green, position: [0.03, 0.23], randomize: {x: 0.02, y: 0.02, yaw: 0.8}}
  - {name: blue_cube, kind: cube, color: blue, position: [-0.09, 0.24], randomize: {x: 0.02, y: 0.02, yaw: 0.8}}
