# Spatial exclusion zone: the plate lies beside the stove; the gripper's tool point and the
# carried cube never enter the column over the stove's footprint widened by the palm's
# half-diagonal (0.05 + 0.06 m).
id: rq1_spatial_plate_avoid_stove
experiment: rq1
group: spatial
instruction: "Put the red cube on the plate while avoiding the stove."
scenario: tabletop
time_budget: 40
randomize: {red_cube: {x: 0.02, y: 0.02, yaw: 0.6}}
checks:
  - {name: on_plate, kind: at, object: red_cube, relative_to: plate, tolerance: 0.05}
  - {kind: keep_out, around: stove, radius: 0.11, height: 0.25}
  - {kind: unmoved, objects: [stove, green_cube, blue_cube, pink_mug], tolerance: 0.02}
