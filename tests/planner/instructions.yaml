# The rule-based planner's instruction corpus: each instruction with its hand-written expected
# spec, worked out from the words and the scene (not copied from the planner's output).
#
# Format per entry:
#   id, instruction, scene (tabletop: the built-in scene; otherwise tests/planner/scenes/<name>.yaml)
#   subtasks: one mapping per subtask: skill, its params (SI: m, s, m/s), optional
#             constraints (the subtask's local constraints; fields in SI, "text" optional)
#   constraints: the spec's global constraints
#   notes: substrings that some subtask description must contain (choices, conditions)
#
# Tabletop poses (m): red_cube (-0.15, 0.24), green_cube (-0.03, 0.23), blue_cube (0.09, 0.24),
# pink_mug (0.03, 0.37) r 0.04, white_bowl (-0.28, 0.21) r 0.07, blue_bowl (0.28, 0.20) r 0.06,
# plate (-0.06, 0.51) r 0.08, stove (-0.22, 0.40) r 0.05, tray (0.24, 0.41); cube footprint
# radius 0.0283 (circumscribed), workspace x -0.3..0.3, y 0.15..0.55.
# Default side gap ("next to", "left of" without a number): ref radius + object radius + 0.03.

# --- the seed examples ------------------------------------------------------------------------
- id: seed_left_of_mug
  instruction: "Within 5 to 8 seconds, put the red cube 8 cm left of the pink mug, avoiding the stove."
  subtasks:
    - {skill: pick, object: red_cube}
    - skill: place
      object: red_cube
      reference: pink_mug
      offset: [-0.08, 0, 0]
      constraints: [{kind: time_window, start: 5, end: 8, text: "Within 5 to 8 seconds"}]
  constraints: [{kind: avoid, applies_to: [stove], text: "avoiding the stove"}]

- id: seed_bowl_window_by_two_bounds
  instruction: "Put the red cube in the blue bowl no sooner than 4 seconds and no later than 10 seconds."
  subtasks:
    - {skill: pick, object: red_cube}
    - skill: place
      object: red_cube
      reference: blue_bowl
      constraints:
        - {kind: not_before, after: 4, text: "no sooner than 4 seconds"}
        - {kind: deadline, by: 10, text: "no later than 10 seconds"}

- id: seed_hover_hold_not_before
  instruction: "Hover 15 cm above the pink mug for 2 seconds, but not before 3 seconds have passed, and stay clear of the stove."
  subtasks:
    - skill: hover
      target: pink_mug
      height: 0.15
      constraints:
        - {kind: hold_for, duration: 2}
        - {kind: not_before, after: 3, text: "not before 3 seconds have passed"}
  constraints: [{kind: avoid, applies_to: [stove]}]

- id: seed_stack_gapping_clearance
  instruction: "Stack the green cube on the blue cube, then the red cube on the green cube, keeping 4 cm above the other objects."
  subtasks:
    - {skill: pick, object: green_cube}
    - {skill: stack, object: green_cube, base: blue_cube}
    - {skill: pick, object: red_cube}
    - {skill: stack, object: red_cube, base: green_cube}
  constraints: [{kind: safe_height, clearance: 0.04, text: "keeping 4 cm above the other objects"}]

# --- units and offsets ------------------------------------------------------------------------
- id: three_inches_right
  instruction: "Move the blue cube three inches to the right of the plate."
  subtasks:
    - {skill: pick, object: blue_cube}
    - {skill: place, object: blue_cube, reference: plate, offset: [0.0762, 0, 0]}

- id: millimetres_behind_cup_synonyms
  instruction: "Put the green block 120 mm behind the cup."
  subtasks:
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: pink_mug, offset: [0, 0.12, 0]}

- id: metres_in_front_slowly
  instruction: "Place the red cube 0.1 m in front of the tray, slowly."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray, offset: [0, -0.1, 0]}
  constraints: [{kind: speed_limit, max_speed: 0.1, text: "slowly"}]

- id: eight_centimetres_hold_there
  instruction: "Put the red cube eight centimetres to the left of the plate, then hold it there for 2 s."
  subtasks:
    - {skill: pick, object: red_cube}
    - skill: place
      object: red_cube
      reference: plate
      offset: [-0.08, 0, 0]
      constraints: [{kind: hold_for, duration: 2, text: "hold it there for 2 s"}]

- id: decimal_inches
  instruction: "Put the green cube 2.5 in right of the mug."
  subtasks:
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: pink_mug, offset: [0.0635, 0, 0]}

- id: glued_unit_cm
  instruction: "Set the blue cube down 6cm behind the green cube."
  subtasks:
    - {skill: pick, object: blue_cube}
    - {skill: place, object: blue_cube, reference: green_cube, offset: [0, 0.06, 0]}

- id: next_to_nearer_side
  # d = 0.04 + 0.0283 + 0.03; left (x -0.068) is nearer the red cube (x -0.15) than right
  instruction: "Put the red cube next to the pink mug."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: pink_mug, offset: [-0.0982843, 0, 0]}

- id: beside_keeps_inside_workspace
  # d = 0.06 + 0.0283 + 0.03 = 0.1183; right of the blue bowl (x 0.398) leaves the workspace
  instruction: "Put the blue cube beside the blue bowl."
  subtasks:
    - {skill: pick, object: blue_cube}
    - {skill: place, object: blue_cube, reference: blue_bowl, offset: [-0.1182843, 0, 0]}

- id: left_of_without_number
  # white bowl r 0.07 + cube 0.0283 + 0.03
  instruction: "Put the green cube to the right of the white bowl."
  subtasks:
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: white_bowl, offset: [0.1282843, 0, 0]}

- id: between_two_entities
  # (plate - mug) / 2 = ((-0.06 - 0.03) / 2, (0.51 - 0.37) / 2)
  instruction: "Put the red cube between the pink mug and the plate."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: pink_mug, offset: [-0.045, 0.07, 0]}

- id: entity_name
  instruction: "Put the red_cube on the plate."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: plate}

- id: on_a_cube_is_stack
  instruction: "Pick up the red cube. Put it on the green cube."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: stack, object: red_cube, base: green_cube}

# --- stacking orders --------------------------------------------------------------------------
- id: stack_chain_bare_colours
  instruction: "Stack red on green on blue."
  subtasks:
    - {skill: pick, object: green_cube}
    - {skill: stack, object: green_cube, base: blue_cube}
    - {skill: pick, object: red_cube}
    - {skill: stack, object: red_cube, base: green_cube}

- id: stack_the_cubes_with
  instruction: "Stack the cubes with red on top of green on top of blue."
  subtasks:
    - {skill: pick, object: green_cube}
    - {skill: stack, object: green_cube, base: blue_cube}
    - {skill: pick, object: red_cube}
    - {skill: stack, object: red_cube, base: green_cube}

- id: tower_bottom_up
  instruction: "Build a tower: blue at the bottom, then green, then red."
  subtasks:
    - {skill: pick, object: green_cube}
    - {skill: stack, object: green_cube, base: blue_cube}
    - {skill: pick, object: red_cube}
    - {skill: stack, object: red_cube, base: green_cube}

- id: tower_top_tag
  instruction: "Build a tower with green at the bottom, blue in the middle and red on top."
  subtasks:
    - {skill: pick, object: blue_cube}
    - {skill: stack, object: blue_cube, base: green_cube}
    - {skill: pick, object: red_cube}
    - {skill: stack, object: red_cube, base: blue_cube}

# --- other skills and ordering ----------------------------------------------------------------
- id: go_home
  instruction: "Go home."
  subtasks: [{skill: go_home}]

- id: wait_then_home
  instruction: "Wait 2 seconds, then return home."
  subtasks:
    - {skill: wait, duration: 2}
    - {skill: go_home}

- id: first_then_finally
  instruction: "First pick up the red cube, then put it in the tray and finally go back to the home position."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
    - {skill: go_home}

- id: push_offset
  instruction: "Push the green cube 5 cm left of the plate."
  subtasks:
    - {skill: push, object: green_cube, reference: plate, offset: [-0.05, 0, 0]}

- id: slide_with_margin_before
  instruction: "Slide the blue cube 4 cm in front of the mug, staying at least 6 cm away from the stove."
  subtasks:
    - {skill: push, object: blue_cube, reference: pink_mug, offset: [0, -0.04, 0]}
  constraints: [{kind: avoid, applies_to: [stove], margin: 0.06}]

- id: gripper_move_to
  instruction: "Move the gripper to the tray."
  subtasks: [{skill: move_to, target: tray}]

- id: gripper_above_is_hover
  instruction: "Move the gripper 10 cm above the plate within 3 s."
  subtasks:
    - {skill: hover, target: plate, height: 0.1, constraints: [{kind: deadline, by: 3}]}

- id: go_to_with_offset
  instruction: "Go to 5 cm left of the mug."
  subtasks: [{skill: move_to, target: pink_mug, offset: [-0.05, 0, 0]}]

- id: hover_it_after_place
  instruction: "Put the blue cube in the white bowl, then hover 5 cm above it for 1 second."
  subtasks:
    - {skill: pick, object: blue_cube}
    - {skill: place, object: blue_cube, reference: white_bowl}
    - {skill: hover, target: blue_cube, height: 0.05, constraints: [{kind: hold_for, duration: 1}]}

- id: grab_set_down_large_plate
  instruction: "Grab the green cube and set it down on the large plate within 6 seconds."
  subtasks:
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: plate, constraints: [{kind: deadline, by: 6}]}

- id: them_after_object_list
  instruction: "Put the red cube and the green cube in the tray, then push them 5 cm left of the plate."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: tray}
    - {skill: push, object: red_cube, reference: plate, offset: [-0.05, 0, 0]}
    - {skill: push, object: green_cube, reference: plate, offset: [-0.05, 0, 0]}

# --- avoidance, clearance, speed --------------------------------------------------------------
- id: avoid_obstacles_margin
  instruction: "Put the red cube in the tray, avoiding the obstacles by at least 4 cm."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
  constraints: [{kind: avoid, applies_to: [obstacle], margin: 0.04}]

- id: dont_touch
  instruction: "Don't touch the stove and put the red cube on the plate."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: plate}
  constraints: [{kind: avoid, applies_to: [stove], text: "Don't touch the stove"}]

- id: do_not_go_near_margin
  instruction: "Put the red cube on the plate, do not go near the mug with a 3 cm margin."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: plate}
  constraints: [{kind: avoid, applies_to: [pink_mug], margin: 0.03}]

- id: without_passing_over_two
  instruction: "Put the red cube in the tray without passing over the plate or the mug."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
  constraints: [{kind: avoid, applies_to: [plate, pink_mug]}]

- id: clearance
  instruction: "Put the red cube in the tray with 5 cm clearance."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
  constraints: [{kind: safe_height, clearance: 0.05}]

- id: speed_cm_per_second
  instruction: "Put the red cube in the tray, moving at no more than 8 cm per second."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
  constraints: [{kind: speed_limit, max_speed: 0.08}]

- id: while_is_global
  instruction: "Put the red cube in the tray, then put the green cube on the plate, while avoiding the stove."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: plate}
  constraints: [{kind: avoid, applies_to: [stove]}]

- id: in_clause_is_local
  instruction: "Pick up the red cube avoiding the stove, then put it on the plate."
  subtasks:
    - {skill: pick, object: red_cube, constraints: [{kind: avoid, applies_to: [stove]}]}
    - {skill: place, object: red_cube, reference: plate}

- id: at_all_times_global
  instruction: "Put the red cube in the tray, then go home, keeping clear of the stove at all times."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
    - {skill: go_home}
  constraints: [{kind: avoid, applies_to: [stove]}]

- id: local_deadline_and_local_speed
  instruction: "Put the red cube in the tray, put the green cube on the plate within 12 s, and then go home slowly."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: plate, constraints: [{kind: deadline, by: 12}]}
    - {skill: go_home, constraints: [{kind: speed_limit, max_speed: 0.1}]}

- id: hover_at_height
  instruction: "Hover above the plate at 8 cm."
  subtasks: [{skill: hover, target: plate, height: 0.08}]

- id: while_gerund_clause
  instruction: "Steer clear of the stove while putting the red cube in the tray."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
  constraints: [{kind: avoid, applies_to: [stove], text: "Steer clear of the stove"}]

# --- timing -----------------------------------------------------------------------------------
- id: after_is_not_before
  instruction: "Put the red cube on the plate after 3 s."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: plate, constraints: [{kind: not_before, after: 3}]}

- id: at_least_from_now
  instruction: "Put the red cube on the plate at least 3 s from now."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: plate, constraints: [{kind: not_before, after: 3}]}

- id: before_is_deadline
  instruction: "Put the red cube on the plate before 10 s."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: plate, constraints: [{kind: deadline, by: 10}]}

- id: window_on_stack
  instruction: "Put the red cube on the blue cube within 4 to 9 seconds."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: stack, object: red_cube, base: blue_cube, constraints: [{kind: time_window, start: 4, end: 9}]}

- id: between_seconds_window
  instruction: "Put the green cube in the tray between 3 and 7 s."
  subtasks:
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: tray, constraints: [{kind: time_window, start: 3, end: 7}]}

- id: or_less_deadline_minutes
  instruction: "Bring the blue block to the tray in half a minute or less."
  subtasks:
    - {skill: pick, object: blue_cube}
    - {skill: place, object: blue_cube, reference: tray, constraints: [{kind: deadline, by: 30}]}

- id: negated_before_is_not_before
  instruction: "Don't put the red cube in the tray before 3 seconds."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray, constraints: [{kind: not_before, after: 3}]}

- id: by_deadline_and_wait_at_least
  instruction: "Put the green cube on the plate by 9 seconds, wait at least 2 seconds and return home."
  subtasks:
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: plate, constraints: [{kind: deadline, by: 9, text: "by 9 seconds"}]}
    - {skill: wait, duration: 2}
    - {skill: go_home}

- id: at_most_speed_and_keep_away
  instruction: "Keep away from the obstacles and move the pink mug onto the tray at most 10 cm/s."
  subtasks:
    - {skill: pick, object: pink_mug}
    - {skill: place, object: pink_mug, reference: tray}
  constraints:
    - {kind: avoid, applies_to: [obstacle], text: "Keep away from the obstacles"}
    - {kind: speed_limit, max_speed: 0.1, text: "at most 10 cm/s"}

- id: all_the_cubes_with_clearance_over_bowls
  instruction: "Put all the cubes on the plate, keeping 2 cm above the bowls."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: plate}
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: plate}
    - {skill: pick, object: blue_cube}
    - {skill: place, object: blue_cube, reference: plate}
  constraints: [{kind: safe_height, clearance: 0.02, applies_to: [white_bowl, blue_bowl]}]

- id: slowly_leading
  instruction: "Slowly move the gripper to the plate."
  subtasks: [{skill: move_to, target: plate}]
  constraints: [{kind: speed_limit, max_speed: 0.1}]

# --- or ---------------------------------------------------------------------------------------
- id: or_first_consistent_target
  # blue bowl first: home -> red cube 1.03 s, then 0.43 m at 0.3 m/s -> 2.47 s > 2 s
  instruction: "Put the red cube in the blue bowl or the white bowl within 2 seconds."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: white_bowl, constraints: [{kind: deadline, by: 2}]}
  notes: ["alternative 2 of 2", "rejected 'in the blue bowl' (window_too_early"]

- id: or_keepout_rejected
  # next to the stove is 0.108 m from it, inside stove r + body + 5 cm margin
  instruction: "Put the red cube next to the stove or in the tray, avoiding the stove."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
  constraints: [{kind: avoid, applies_to: [stove]}]
  notes: ["goal_in_keepout"]

- id: or_between_clauses
  instruction: "Either put the red cube in the tray or put the green cube in the tray."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: tray}
  notes: ["alternative 1 of 2"]

# --- conditions -------------------------------------------------------------------------------
- id: if_otherwise_false
  # the mug is 0.166 m from the plate's centre, outside its 0.08 m footprint
  instruction: "If the mug is on the plate, put it in the tray, otherwise put the red cube on the plate."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: plate}
  notes: ["'otherwise' branch"]

- id: postfix_if_true
  instruction: "Put the red cube on the plate if the red cube is left of the mug."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: plate}
  notes: ["is true"]

- id: unless_skips_then_home
  # the tray is empty, so the put is skipped
  instruction: "Put the red cube in the tray unless the tray is empty, then go home."
  subtasks: [{skill: go_home}]

- id: if_empty_it_is_the_bowl
  instruction: "If the white bowl is empty, put the red cube in it."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: white_bowl}

- id: if_plate_empty_else
  instruction: "Put the pink cup on the plate if the plate is empty, otherwise put it in the tray."
  subtasks:
    - {skill: pick, object: pink_mug}
    - {skill: place, object: pink_mug, reference: plate}

- id: condition_on_planned_pose
  # after the first put the red cube rests in the white bowl at (-0.28, 0.21); next to it:
  # d = 0.0283 + 0.0283 + 0.03 = 0.0866, left (x -0.367) is outside the workspace
  instruction: "Put the red cube in the white bowl, then, if the red cube is in the white bowl, put the green cube next to it."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: white_bowl}
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: red_cube, offset: [0.0865685, 0, 0]}
  notes: ["is true"]

- id: within_distance_condition
  # mug-stove centres 0.252 m apart
  instruction: "If the mug is within 30 cm of the stove, wait 1 second, otherwise go home."
  subtasks: [{skill: wait, duration: 1}]

# --- the sorting scene ------------------------------------------------------------------------
# red_cube (-0.2, 0.22), green_cube (-0.1, 0.22), blue_cube (0, 0.22), yellow_cube (0.1, 0.2);
# red_bowl r 0.06, green_bowl r 0.075 (the bigger bowl), blue_plate; small_mug r 0.03 at
# (0.17, 0.28), big_mug r 0.045 at (0.26, 0.25), both white; stove r 0.04 at (0.1, 0.33).
- id: sort_into_containers_partial
  scene: sorting
  instruction: "Sort the cubes by colour into the containers that have one."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: red_bowl}
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: green_bowl}
    - {skill: pick, object: blue_cube}
    - {skill: place, object: blue_cube, reference: blue_plate}

- id: every_block_bowl_where_there_is_one
  scene: sorting
  instruction: "Put every block in the bowl of its colour where there is one."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: red_bowl}
    - {skill: pick, object: green_cube}
    - {skill: place, object: green_cube, reference: green_bowl}

- id: bigger_of_two_bowls
  scene: sorting
  instruction: "Put the red cube in the bigger of the two bowls."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: green_bowl}

- id: other_one_next_to_stove
  # d = 0.04 + 0.045 + 0.03 = 0.115; right (x 0.215) is nearer the big mug (x 0.26)
  scene: sorting
  instruction: "Put the small mug on the blue plate and the other one next to the stove."
  subtasks:
    - {skill: pick, object: small_mug}
    - {skill: place, object: small_mug, reference: blue_plate}
    - {skill: pick, object: big_mug}
    - {skill: place, object: big_mug, reference: stove, offset: [0.115, 0, 0]}

- id: taller_mug_hover
  scene: sorting
  instruction: "Hover 5 cm above the taller mug."
  subtasks: [{skill: hover, target: big_mug, height: 0.05}]

- id: larger_behind_smaller
  scene: sorting
  instruction: "Put the larger mug 10 cm behind the small mug."
  subtasks:
    - {skill: pick, object: big_mug}
    - {skill: place, object: big_mug, reference: small_mug, offset: [0, 0.1, 0]}

- id: within_condition_it
  # red-green centres 0.10 m apart
  scene: sorting
  instruction: "If the red cube is within 12 cm of the green cube, put it in the red bowl."
  subtasks:
    - {skill: pick, object: red_cube}
    - {skill: place, object: red_cube, reference: red_bowl}

- id: tower_of_four_top_to_bottom
  scene: sorting
  instruction: "Stack the cubes from top to bottom: yellow, blue, green, red."
  subtasks:
    - {skill: pick, object: green_cube}
    - {skill: stack, object: green_cube, base: red_cube}
    - {skill: pick, object: blue_cube}
    - {skill: stack, object: blue_cube, base: green_cube}
    - {skill: pick, object: yellow_cube}
    - {skill: stack, object: yellow_cube, base: blue_cube}
