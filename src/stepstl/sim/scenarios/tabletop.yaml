# The tabletop of the seed's RQ1 tasks, with the entity names, labels and roles of
# stepstl.world's tabletop scene, laid out inside the UR3e's reach (about 0.5 m from the base):
# three cubes to move, a pink mug, two bowls and a plate to put things in or on, a tray as a goal
# region, and a stove region the arm must avoid. The seed's instruction "put the red cube 8 cm
# left of the pink mug, avoiding the stove" is feasible with the default 5 cm avoid margin: the
# target lies 17 cm from the stove, past its keep-out (stove 5 + palm 6.2 + margin 5 cm).
name: tabletop
description: RQ1 tabletop - three cubes, a pink mug, two bowls, a plate, a tray and a stove
seed: 0
objects:
  - {name: stove, kind: stove, color: black, position: [-0.22, 0.40], randomize: {x: 0.01, y: 0.01}}
  - {name: plate, kind: plate, color: white, size: [0.08, 0.006], position: [-0.06, 0.51], randomize: {x: 0.005, y: 0.005}}
  - {name: pink_mug, kind: mug, color: pink, position: [0.03, 0.37], randomize: {x: 0.005, y: 0.005, yaw: 0.5}}
  - {name: tray, kind: tray, color: grey, position: [0.24, 0.41], randomize: {x: 0.005, y: 0.005}}
  - {name: white_bowl, kind: bowl, color: white, position: [-0.28, 0.21], randomize: {x: 0.01, y: 0.01}}
  - {name: blue_bowl, kind: bowl, color: blue, size: [0.06, 0.025], position: [0.28, 0.20], randomize: {x: 0.01, y: 0.01}}
  - {name: red_cube, kind: cube, color: red, position: [-0.15, 0.24], randomize: {x: 0.015, y: 0.015, yaw: 0.5}}
  - {name: green_cube, kind: cube, color: green, position: [-0.03, 0.23], randomize: {x: 0.015, y: 0.015, yaw: 0.5}}
  - {name: blue_cube, kind: cube, color: blue, position: [0.09, 0.24], randomize: {x: 0.015, y: 0.015, yaw: 0.5}}
