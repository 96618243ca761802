# Hand-written everyday episodes (issue 16): commands in the words people use, on scenes where
# the wrong reading picks a different object, and commands that must be refused with nothing
# moving. Written by hand, not drawn from the training query sampler or its templates.
# `triangulang bench --episodes scenes/episodes/everyday.yaml --perception trianguLang --out DIR`
# xy [m] in the robot base frame (x forward across the table, y to the robot's left); the
# operator stands behind the robot, so "my left" is the robot's left.
# expect: null with expect_failure: not_understood = the grammar must refuse the command;
# with no expect_failure = the object is absent (not_found).

scenes:
  # two red mugs: one near the robot, one beside the plate
  cup_plate: &cup_plate
    objects:
      - {name: mug_near, class: mug, color: red, xy: [0.48, 0.20], yaw_deg: 90}
      - {name: mug_far, class: mug, color: red, xy: [0.80, -0.18], yaw_deg: 90}
      - {name: plate_0, class: plate, color: purple, xy: [0.78, 0.06]}
  # two yellow balls: one near the robot, one beside the box at the back
  balls_box: &balls_box
    objects:
      - {name: ball_a, class: ball, color: yellow, xy: [0.50, -0.15]}
      - {name: ball_b, class: ball, color: yellow, xy: [0.75, 0.10]}
      - {name: box_0, class: box, color: black, xy: [0.82, 0.28]}
      - {name: cube_0, class: cube, color: green, xy: [0.55, 0.22], yaw_deg: 20}
  # a blue cube between a white mug and a white bowl, another one off to the back left
  between: &between
    objects:
      - {name: mug_0, class: mug, color: white, xy: [0.62, 0.25], yaw_deg: 90}
      - {name: bowl_0, class: bowl, color: white, xy: [0.64, -0.22]}
      - {name: cube_mid, class: cube, color: blue, xy: [0.63, 0.02], yaw_deg: 10}
      - {name: cube_side, class: cube, color: blue, xy: [0.85, 0.30], yaw_deg: 40}
  # three orange cans in a row, a tall bottle and a plate
  cans: &cans
    objects:
      - {name: can_1, class: can, color: orange, xy: [0.62, 0.25]}
      - {name: can_2, class: can, color: orange, xy: [0.62, 0.05]}
      - {name: can_3, class: can, color: orange, xy: [0.62, -0.15]}
      - {name: bottle_0, class: bottle, color: blue, xy: [0.85, 0.20]}
      - {name: plate_0, class: plate, color: white, xy: [0.82, -0.25]}
  # a big and a small red cube, a green ball
  sizes: &sizes
    objects:
      - {name: cube_big, class: cube, color: red, xy: [0.55, 0.15], size: 1.3, yaw_deg: 15}
      - {name: cube_small, class: cube, color: red, xy: [0.55, -0.10], size: 0.8}
      - {name: ball_0, class: ball, color: green, xy: [0.78, 0.00]}
  # two green bottles on either side of a yellow mug
  bottles: &bottles
    objects:
      - {name: bottle_a, class: bottle, color: green, xy: [0.55, 0.25]}
      - {name: bottle_b, class: bottle, color: green, xy: [0.75, -0.25]}
      - {name: mug_0, class: mug, color: yellow, xy: [0.70, 0.05], yaw_deg: 90}

episodes:
  # ---- cup and plate ------------------------------------------------------------------
  - {id: cup-closest-to-plate, scene: *cup_plate, command: "pick up the cup closest to the plate", expect: mug_far}
  - {id: mug-nearest-to-you, scene: *cup_plate, command: "grab the mug nearest to you", expect: mug_near}
  - {id: mug-farthest-from-plate, scene: *cup_plate, command: "the mug that is farthest from the plate, please", expect: mug_near}
  - {id: mug-closest-to-me, scene: *cup_plate, command: "could you hand me the mug closest to me", expect: mug_near}
  - {id: mug-on-the-right, scene: *cup_plate, command: "take the mug on the right", expect: mug_far}
  - {id: purple-plate, scene: *cup_plate, command: "get the purple plate", expect: plate_0}
  - {id: mug-which-is-left-of-plate, scene: *cup_plate, command: "the mug which is left of the plate", expect: mug_near}
  - {id: mug-nearest-the-plate, scene: *cup_plate, command: "fetch the mug nearest the plate", expect: mug_far}
  - {id: red-violin, scene: *cup_plate, command: "pick up the red violin", expect: null, expect_failure: not_understood}
  - {id: third-mug, scene: *cup_plate, command: "grab the third mug", expect: null}
  - {id: dont-touch-plate, scene: *cup_plate, command: "don't touch the plate", expect: null, expect_failure: not_understood}
  - {id: just-the-mug, scene: *cup_plate, command: "pick up the mug", expect: null, expect_failure: ambiguous}

  # ---- two balls and a box ------------------------------------------------------------
  - {id: ball-nearest-to-you, scene: *balls_box, command: "the ball that is nearest to you", expect: ball_a}
  - {id: ball-closest-to-box, scene: *balls_box, command: "grab the ball closest to the box", expect: ball_b}
  - {id: ball-next-to-box, scene: *balls_box, command: "pick up the ball next to the box", expect: ball_b}
  - {id: second-ball-from-left, scene: *balls_box, command: "take the second ball from the left", expect: ball_a}
  - {id: yellow-thing-on-right, scene: *balls_box, command: "the yellow thing on the right", expect: ball_a}
  - {id: green-one, scene: *balls_box, command: "hand me the green one", expect: cube_0}
  - {id: biggest-object, scene: *balls_box, command: "pick up the biggest object", expect: box_0}
  - {id: smallest-thing, scene: *balls_box, command: "grab the smallest thing", expect: cube_0}
  - {id: ball-behind-cube, scene: *balls_box, command: "the ball behind the cube", expect: ball_b}
  - {id: the-balls, scene: *balls_box, command: "pick up the balls", expect: null, expect_failure: not_understood}
  - {id: ball-and-cube, scene: *balls_box, command: "grab the ball and the cube", expect: null, expect_failure: not_understood}
  - {id: white-cube, scene: *balls_box, command: "pick up the white cube", expect: null}

  # ---- between ------------------------------------------------------------------------
  - {id: cube-between-mug-and-bowl, scene: *between, command: "pick up the cube between the mug and the bowl", expect: cube_mid}
  - {id: blue-cube-on-left, scene: *between, command: "the blue cube on the left", expect: cube_side}
  - {id: cube-in-front-of-bowl, scene: *between, command: "grab the cube in front of the bowl", expect: cube_mid}
  - {id: white-thing-on-right, scene: *between, command: "the white thing on the right", expect: bowl_0}
  - {id: white-mug, scene: *between, command: "fetch the white coffee mug", expect: mug_0}
  - {id: farthest-cube, scene: *between, command: "the farthest cube, please", expect: cube_side}
  - {id: cube-behind-mug, scene: *between, command: "the cube behind the mug", expect: cube_side}
  - {id: fifth-cube, scene: *between, command: "pick up the fifth cube", expect: null}
  - {id: cube-thats-closest-to-bowl, scene: *between, command: "the cube that's closest to the bowl", expect: cube_mid}
  - {id: spaceship, scene: *between, command: "grab the spaceship", expect: null, expect_failure: not_understood}

  # ---- three cans ---------------------------------------------------------------------
  - {id: second-can-from-left, scene: *cans, command: "pick up the second can from the left", expect: can_2}
  - {id: third-can-from-left, scene: *cans, command: "the third can from the left", expect: can_3}
  - {id: first-can-from-right, scene: *cans, command: "take the first can from the right", expect: can_3}
  - {id: can-in-the-middle, scene: *cans, command: "grab the can in the middle", expect: can_2}
  - {id: rightmost-can, scene: *cans, command: "the rightmost can", expect: can_3}
  - {id: left-one-of-three-cans, scene: *cans, command: "the left one of the three cans", expect: can_1}
  - {id: fourth-can, scene: *cans, command: "the fourth can from the left", expect: null}
  - {id: can-next-to-plate, scene: *cans, command: "the can next to the plate", expect: can_3}
  - {id: tall-thing, scene: *cans, command: "pick up the tall thing", expect: bottle_0}
  - {id: short-can, scene: *cans, command: "the short can", expect: null, expect_failure: ambiguous}
  - {id: all-the-cans, scene: *cans, command: "pick up all the cans", expect: null, expect_failure: not_understood}
  - {id: can-closest-to-bottle, scene: *cans, command: "the can that is closest to the bottle", expect: can_1}

  # ---- sizes --------------------------------------------------------------------------
  - {id: small-red-cube, scene: *sizes, command: "pick up the small red cube", expect: cube_small}
  - {id: bigger-cube, scene: *sizes, command: "grab the bigger cube", expect: cube_big}
  - {id: large-cube, scene: *sizes, command: "the large cube please", expect: cube_big}
  - {id: little-one, scene: *sizes, command: "hand me the little one", expect: cube_small}
  - {id: cube-left-of-ball, scene: *sizes, command: "the cube left of the ball", expect: cube_big}
  - {id: cube-not-red, scene: *sizes, command: "the cube that is not red", expect: null, expect_failure: not_understood}

  # ---- bottles ------------------------------------------------------------------------
  - {id: bottle-on-my-right, scene: *bottles, command: "the bottle on my right", expect: bottle_b}
  - {id: bottle-on-your-left, scene: *bottles, command: "pick up the bottle on your left", expect: bottle_a}
  - {id: bottle-nearest-to-me, scene: *bottles, command: "grab the bottle nearest to me", expect: bottle_a}
  - {id: bottle-farthest-from-you, scene: *bottles, command: "the bottle farthest from you", expect: bottle_b}
  - {id: yellow-cup, scene: *bottles, command: "could you get me the yellow cup", expect: mug_0}
  - {id: crimson-mug, scene: *bottles, command: "the crimson mug", expect: null}
  - {id: bottle-right-of-mug, scene: *bottles, command: "the bottle to the right of the mug", expect: bottle_b}
  - {id: green-bottle-behind-mug, scene: *bottles, command: "the green bottle behind the mug", expect: bottle_b}
  - {id: shell-text, scene: *bottles, command: "rm -f *.txt", expect: null, expect_failure: not_understood}

  # ---- the default scene --------------------------------------------------------------
  - {id: default-crimson-cup, command: "could you grab the crimson cup, please", expect: mug_0}
  - {id: default-yellow-thing, command: "the yellow thing", expect: ball_0}
  - {id: default-object-closest-to-plate, command: "the object closest to the plate", expect: ball_0}
  - {id: default-bottle-on-my-right, command: "the bottle on my right", expect: bottle_0}
  - {id: default-third-cube, command: "pick up the third cube", expect: null}
  - {id: default-pick-it-up, command: "pick it up", expect: null, expect_failure: not_understood}
