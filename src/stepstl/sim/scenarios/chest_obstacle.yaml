# RQ2: pick a cube out of an open chest with an obstacle standing on the straight approach path
# from the home pose (tcp at x 0.0, y 0.17, z 0.28) to the chest.
name: chest_obstacle
description: RQ2 - a cube inside an open chest, an obstacle on the approach path
seed: 0
objects:
  - {name: chest, kind: chest, color: brown, size: [0.07, 0.06, 0.045], position: [0.15, 0.42], randomize: {x: 0.01, y: 0.01}}
  - {name: yellow_cube, kind: cube, color: yellow, rests_on: chest, position: [0.0, 0.0], randomize: {x: 0.01, y: 0.01, yaw: 0.4}}
  - {name: obstacle, kind: obstacle, color: gray, size: [0.015, 0.015, 0.12], position: [0.06, 0.27], randomize: {x: 0.005, y: 0.005}}
