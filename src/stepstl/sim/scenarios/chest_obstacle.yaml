# RQ2: pick a cube out of an open chest with an obstacle standing on the approach path.
# The obstacle (18 cm tall) stands on the line from the home pose (tcp at x 0.0, y 0.17) to the
# chest: an approach that travels below about 0.2 m hits it; one at 0.22 m or higher clears it,
# and the grasp inside the chest is then free of it.
name: chest_obstacle
description: RQ2 - a cube inside an open chest, an obstacle on the approach path
seed: 0
objects:
  - {name: chest, kind: chest, color: brown, size: [0.08, 0.07, 0.032], position: [0.15, 0.42], randomize: {x: 0.01, y: 0.01}}
  - {name: yellow_cube, kind: cube, color: yellow, rests_on: chest, position: [0.0, 0.0], randomize: {x: 0.01, y: 0.01, yaw: 0.4}}
  - {name: obstacle, kind: obstacle, color: grey, size: [0.015, 0.015, 0.09], position: [0.06, 0.27], randomize: {x: 0.005, y: 0.005}}
