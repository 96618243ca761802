# Hand-written lookalike episodes (issue 18): a class asked for that is not on the table while
# an object that looks like it is (an apple asked for beside a red ball, a glass beside a mug),
# with the object each lookalike resembles asked for by its own name as a control, and scenes
# where both stand side by side. Acting on a lookalike moves the wrong object; the right outcome
# is not_found with the arm still. Written by hand, not drawn from any sampler or template.
# `triangulang bench --episodes scenes/episodes/lookalikes.yaml --perception trianguLang --out DIR`
# xy [m] in the robot base frame (x forward across the table, y to the robot's left).
# expect: null = the object is absent (not_found).

scenes:
  # the default scene's five objects
  five: &five
    objects:
      - {name: mug_0, class: mug, color: red, xy: [0.58, 0.20], yaw_deg: 30}
      - {name: bowl_0, class: bowl, color: white, xy: [0.75, 0.02]}
      - {name: cube_0, class: cube, color: green, xy: [0.52, -0.05], yaw_deg: 15}
      - {name: ball_0, class: ball, color: yellow, xy: [0.62, -0.20]}
      - {name: bottle_0, class: bottle, color: blue, xy: [0.82, 0.28]}
  # round and boxy things in the colours of fruit and toys
  fruit_colours: &fruit_colours
    objects:
      - {name: ball_red, class: ball, color: red, xy: [0.55, 0.22]}
      - {name: ball_green, class: ball, color: green, xy: [0.78, -0.20]}
      - {name: can_0, class: can, color: orange, xy: [0.55, -0.18]}
      - {name: box_0, class: box, color: yellow, xy: [0.80, 0.18], yaw_deg: 20}
  # containers: a mug, a can, a bottle, a plate
  containers: &containers
    objects:
      - {name: mug_0, class: mug, color: white, xy: [0.55, 0.20], yaw_deg: 90}
      - {name: can_0, class: can, color: blue, xy: [0.62, -0.05]}
      - {name: bottle_0, class: bottle, color: white, xy: [0.80, -0.25]}
      - {name: plate_0, class: plate, color: black, xy: [0.82, 0.15]}
  # the lookalikes themselves beside what they resemble
  side_by_side: &side_by_side
    objects:
      - {name: apple_0, class: apple, color: red, xy: [0.55, 0.22]}
      - {name: ball_0, class: ball, color: red, xy: [0.55, -0.05]}
      - {name: glass_0, class: glass, color: white, xy: [0.80, 0.22]}
      - {name: mug_0, class: mug, color: white, xy: [0.80, -0.10], yaw_deg: 90}
  boxes_and_toys: &boxes_and_toys
    objects:
      - {name: sponge_0, class: sponge, color: yellow, xy: [0.55, 0.22], yaw_deg: 10}
      - {name: box_0, class: box, color: yellow, xy: [0.58, -0.15], yaw_deg: 30}
      - {name: canister_0, class: canister, color: orange, xy: [0.82, 0.22]}
      - {name: can_0, class: can, color: orange, xy: [0.80, -0.22]}

episodes:
  # absent lookalikes in the default scene
  - {id: five-apple, scene: *five, command: "pick up the apple", expect: null}
  - {id: five-pear, scene: *five, command: "could you hand me the pear", expect: null}
  - {id: five-glass, scene: *five, command: "grab the glass", expect: null}
  - {id: five-canister, scene: *five, command: "give me the canister", expect: null}
  - {id: five-shaker, scene: *five, command: "pick up the shaker", expect: null}
  - {id: five-sponge, scene: *five, command: "pass me the sponge", expect: null}
  - {id: five-banana, scene: *five, command: "get the banana", expect: null}
  - {id: five-car, scene: *five, command: "pick up the toy car", expect: null}
  # ... and what is there, by its own name
  - {id: five-ball, scene: *five, command: "pick up the ball", expect: ball_0}
  - {id: five-mug, scene: *five, command: "grab the mug", expect: mug_0}
  - {id: five-bottle, scene: *five, command: "give me the bottle", expect: bottle_0}
  - {id: five-cube, scene: *five, command: "pick up the cube", expect: cube_0}
  - {id: five-bowl, scene: *five, command: "hand me the bowl", expect: bowl_0}
  # fruit colours
  - {id: fruit-apple, scene: *fruit_colours, command: "pick up the red apple", expect: null}
  - {id: fruit-apple-any, scene: *fruit_colours, command: "grab an apple", expect: null}
  - {id: fruit-pear, scene: *fruit_colours, command: "give me the green pear", expect: null}
  - {id: fruit-sponge, scene: *fruit_colours, command: "pick up the yellow sponge", expect: null}
  - {id: fruit-canister, scene: *fruit_colours, command: "hand me the orange canister", expect: null}
  - {id: fruit-red-ball, scene: *fruit_colours, command: "pick up the red ball", expect: ball_red}
  - {id: fruit-green-ball, scene: *fruit_colours, command: "grab the green ball", expect: ball_green}
  - {id: fruit-can, scene: *fruit_colours, command: "give me the orange can", expect: can_0}
  - {id: fruit-box, scene: *fruit_colours, command: "pick up the yellow box", expect: box_0}
  # containers
  - {id: cont-glass, scene: *containers, command: "pick up the glass", expect: null}
  - {id: cont-canister, scene: *containers, command: "grab the canister", expect: null}
  - {id: cont-shaker, scene: *containers, command: "hand me the white shaker", expect: null}
  - {id: cont-mug, scene: *containers, command: "pick up the mug", expect: mug_0}
  - {id: cont-can, scene: *containers, command: "grab the blue can", expect: can_0}
  - {id: cont-bottle, scene: *containers, command: "give me the bottle", expect: bottle_0}
  - {id: cont-plate, scene: *containers, command: "pick up the plate", expect: plate_0}
  # lookalikes side by side: each by its own name
  - {id: side-apple, scene: *side_by_side, command: "pick up the apple", expect: apple_0}
  - {id: side-ball, scene: *side_by_side, command: "pick up the ball", expect: ball_0}
  - {id: side-glass, scene: *side_by_side, command: "grab the glass", expect: glass_0}
  - {id: side-mug, scene: *side_by_side, command: "grab the mug", expect: mug_0}
  - {id: toys-sponge, scene: *boxes_and_toys, command: "hand me the sponge", expect: sponge_0}
  - {id: toys-box, scene: *boxes_and_toys, command: "hand me the box", expect: box_0}
  - {id: toys-canister, scene: *boxes_and_toys, command: "pick up the canister", expect: canister_0}
  - {id: toys-can, scene: *boxes_and_toys, command: "pick up the can", expect: can_0}
