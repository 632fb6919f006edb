# FOURTH HELD-OUT split of the formalizer corpus (issue 13, round 4): written before any parser
# change of that round, in the style of other people and other projects: robot-learning dataset
# language (CALVIN / LIBERO / RT-1 / BridgeData: "pick up the red block and put it in the
# drawer", "push the blue block left", "stack the blocks", "open the gripper"), non-native
# phrasing, very short commands, long chatty multi-step requests, lab-notebook style, things not
# in the scene, empty windows and goals inside keep-outs, on the existing scenes. Never used to
# change the parser: a miss is fixed, if at all, by a tuned entry showing the same phenomenon.
# Conventions fixed when it was written (before any code; docs/semantics.md):
#   "stack the blocks" (blocks of different sizes): a tower, largest at the bottom;
#   a push / move by a distance with no reference: the target is the object's position plus the
#     distance, as an offset from the nearest entity that is not manipulated (as t167);
#   "push X left" with no distance, "a bit to the left": refused, naming the words (no default
#     offset: any guess would be planned silently and is as likely wrong as right);
#   "quickly", "twice", "anywhere but X", "Otherwise" with no "if", gripper open/close, rotate,
#     turn on: refused naming the word (nothing in the catalog says it);
#   "N seconds from now": a point in time, like "at t=N" (a 1 s window around it);
#   "wait until N s" as the plan's first step: wait N s;
#   an instruction naming an entity the scene lacks is refused for the entity even when it has
#     other unmapped words ("close the drawer").
# Notation: tests/planner/corpus_spec.py.
# --- robot-learning dataset style ------------------------------------------------------------
- [z001, lab, "pick up the red block and put it in the drawer", "!entity"]
- [z002, lab, "push the blue block left", "!unmapped:left"]
- [z003, desk, "stack the blocks", "S orange_block yellow_block; S purple_block orange_block"]
- [z004, lab, "open the gripper", "!unmapped:open"]
- [z005, tabletop, "pick up the red cube", "pick red_cube"]
- [z006, tabletop, "lift the green block", "pick green_cube"]
- [z007, tabletop, "place the blue cube in the tray", "P blue_cube tray"]
- [z008, lab, "put the sponge in the tray", "P green_sponge tray"]
- [z009, lab, "move the white cup to the dish", "P white_cup dish"]
- [z010, tabletop, "put the red block on top of the green block", "S red_cube green_cube"]
- [z011, lab, "take the blue block and place it on the scale", "P blue_block scale"]
- [z012, tabletop, "slide the blue cube 5 cm to the left", "push blue_cube blue_bowl -24,4"]
- [z013, lab, "push the red block 4 cm forward", "push red_block dish -5,-16"]
- [z014, lab, "lift the cup", "pick white_cup"]
- [z015, lab, "put the red block in the pink bowl", "!entity"]
- [z016, kitchen, "grasp the yellow mug and place it on the cutting board", "P yellow_mug cutting_board"]
- [z017, kitchen, "put the green block in the bowl", "P green_block white_bowl"]
- [z018, sorting, "put the red cube in the red bowl and the blue cube in the green bowl", "P red_cube red_bowl; P blue_cube green_bowl"]
- [z019, sorting, "pick the yellow cube and place it on the blue plate", "P yellow_cube blue_plate"]
- [z020, tabletop, "turn on the stove", "!unmapped:turn"]
- [z021, lab, "close the drawer", "!entity"]
- [z075, tabletop, "rotate the pink mug", "!unmapped:rotate"]
- [z076, lab, "put the red block on the scale and the blue block on the dish, avoid the burner", "P red_block scale; P blue_block dish || {avoid burner}"]
- [z077, kitchen, "pick up the green block, then place it in the white bowl within 8 seconds", "P green_block white_bowl {deadline 8}"]
- [z078, desk, "put the red cup on the green plate, then the blue cup in the basket", "P red_cup green_plate; P blue_cup basket"]
- [z079, tabletop, "move the cube in the middle to the plate", "P green_cube plate"]
# --- non-native phrasing ---------------------------------------------------------------------
- [z023, tabletop, "Please you put red cube into the tray.", "P red_cube tray"]
- [z024, lab, "Take the sponge and make it go on the scale.", "P green_sponge scale"]
- [z025, desk, "Put please the orange block inside of basket.", "P orange_block basket"]
- [z026, kitchen, "You must to put the blue box on cutting board.", "P blue_box cutting_board"]
- [z027, sorting, "Cube green, put it in bowl red.", "P green_cube red_bowl"]
- [z028, tabletop, "Can you putting the pink mug on the plate?", "P pink_mug plate"]
- [z029, lab, "The red block, I want it on the dish in 5 second.", "P red_block dish {deadline 5}"]
- [z030, desk, "Put the blue cup to the green plate.", "P blue_cup green_plate"]
- [z031, kitchen, "Bring the paper towel at the cutting board.", "P paper_towel cutting_board"]
# --- very short ------------------------------------------------------------------------------
- [z032, tabletop, "Red cube, tray.", "P red_cube tray"]
- [z033, lab, "Sponge to dish.", "P green_sponge dish"]
- [z034, desk, "Home.", "home"]
- [z035, tabletop, "Stack blue on green.", "S blue_cube green_cube"]
- [z036, kitchen, "Mug on board.", "P yellow_mug cutting_board"]
- [z037, sorting, "Yellow cube -> blue plate.", "P yellow_cube blue_plate"]
- [z038, lab, "Wait 3 s.", "wait 3"]
# --- long, chatty, multi-step ----------------------------------------------------------------
- [z039, tabletop, "Okay so first I need you to grab the red cube and put it in the white bowl, and after that could you move the blue cube onto the plate? Thanks a lot!", "P red_cube white_bowl; P blue_cube plate"]
- [z040, lab, "Hi robot! Let's tidy up the bench: the red block goes on the dish, the blue block goes on the scale, and then please return home when you're done.", "P red_block dish; P blue_block scale; home"]
- [z041, desk, "Alright, here's the plan. Put the purple block in the bin. Then put the orange block in the basket. Finally go back home.", "P purple_block bin; P orange_block basket; home"]
- [z042, kitchen, "When you get a chance, I'd like the red box on the cutting board and the blue box in the white bowl, in that order please.", "P red_box cutting_board; P blue_box white_bowl"]
- [z043, sorting, "So, what I need is: the red cube in the red bowl within 10 seconds, then the green cube in the green bowl, and finally wait 2 seconds.", "P red_cube red_bowl {deadline 10}; P green_cube green_bowl; wait 2"]
# --- lab-notebook style ----------------------------------------------------------------------
- [z044, lab, "Step 1: red block -> dish. Step 2: blue block -> scale.", "P red_block dish; P blue_block scale"]
- [z045, lab, "Trial 3: place sponge in tray, t < 8 s.", "P green_sponge tray {deadline 8}"]
- [z046, desk, "1) orange block to basket; 2) wait 2 s; 3) return home.", "P orange_block basket; wait 2; home"]
- [z047, tabletop, "Task: red_cube -> tray (deadline 6 s).", "P red_cube tray {deadline 6}"]
- [z048, kitchen, "Protocol: move blue_box onto cutting_board, hold 3 s.", "P blue_box cutting_board {hold 3}"]
- [z049, lab, "Obs: burner hot. Put white_cup on dish, avoid burner.", "P white_cup dish || {avoid burner}"]
# --- offsets and places ----------------------------------------------------------------------
- [z050, lab, "Put the blue block 6 cm to the right of the dish.", "P blue_block dish 6,0"]
- [z051, tabletop, "Place the green cube 10 cm in front of the plate.", "P green_cube plate 0,-10"]
- [z052, desk, "Put the purple block 5 cm right and 4 cm in front of the bin.", "P purple_block bin 5,-4"]
- [z053, kitchen, "Set the green block next to the white bowl.", "P green_block white_bowl 12.33,0"]
- [z054, sorting, "Put the yellow cube 10 cm in front of the red bowl.", "P yellow_cube red_bowl 0,-10"]
- [z080, lab, "Hover 5 cm above the dish for 2 seconds.", "hover dish 5 {hold 2}"]
- [z081, lab, "Put the blue block on the scale at no more than 3 cm/s.", "P blue_block scale || {speed 3}"]
# --- must refuse: no such entity -------------------------------------------------------------
- [z055, tabletop, "Put the red cube in the drawer.", "!entity"]
- [z056, desk, "Put the stapler in the basket.", "!entity"]
- [z057, kitchen, "Put the blue box in the sink.", "!entity"]
- [z058, sorting, "Move the purple cube onto the blue plate.", "!entity"]
- [z059, lab, "Put the yellow block on the scale.", "!entity"]
- [z060, tabletop, "Open the drawer and put the green cube inside.", "!entity"]
# --- must refuse: empty windows --------------------------------------------------------------
- [z061, lab, "Put the red block on the dish between 7 and 3 seconds.", "!window"]
- [z062, tabletop, "Place the blue cube in the tray within 6 to 6 s.", "!window"]
- [z063, desk, "Put the orange block in the basket in 9-4 s.", "!window"]
- [z064, kitchen, "Wait 6 s, then put the red box on the cutting board within 4 s.", "!window"]
# --- must refuse: goal inside a keep-out -----------------------------------------------------
- [z065, lab, "Put the blue block 2 cm to the right of the burner, staying away from the burner.", "!keepout"]
- [z066, tabletop, "Put the red cube in the white bowl while keeping 8 cm away from the white bowl.", "!keepout"]
- [z067, desk, "Place the orange block in the bin, but stay 5 cm from the bin.", "!keepout"]
# --- round-3 gaps, in other people's words ---------------------------------------------------
- [z068, tabletop, "Put the red cube in the tray 5 seconds from now.", "P red_cube tray {window 4.5 5.5}"]
- [z069, lab, "Wait until 4 s, then put the sponge in the tray.", "wait 4; P green_sponge tray"]
- [z070, desk, "Quickly put the orange block in the basket.", "!unmapped:quickly"]
- [z071, tabletop, "Push the green cube twice.", "!unmapped:twice"]
- [z072, lab, "Move the blue block a bit to the left.", "!unmapped:a bit"]
- [z073, tabletop, "Put the blue cube anywhere but the tray.", "!unmapped:anywhere but"]
- [z074, sorting, "Put the red cube in the red bowl. Otherwise put it on the blue plate.", "!unmapped:otherwise"]
