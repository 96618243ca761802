# Hand-written episodes of objects resting on others (issue 18): a box carrying a ball or a can
# must be refused as blocked (lifting it spills its load; the arm stays still), the load itself
# may be picked off it, and a free box near a tall neighbour or beside a loaded box must not
# be refused. Written by hand, not drawn from any sampler or template.
# `triangulang bench --episodes scenes/episodes/loads.yaml --perception trianguLang --out DIR`
# xy [m] in the robot base frame (x forward across the table, y to the robot's left);
# `on: NAME` rests an object on another (it is dropped there and settles before the capture).

scenes:
  ball_on_box: &ball_on_box
    objects:
      - {name: box_0, class: box, color: blue, xy: [0.62, 0.10], yaw_deg: 20}
      - {name: ball_0, class: ball, color: yellow, xy: [0.62, 0.10], on: box_0}
      - {name: mug_0, class: mug, color: red, xy: [0.55, -0.20], yaw_deg: 60}
      - {name: bottle_0, class: bottle, color: green, xy: [0.82, -0.05]}
  can_on_box: &can_on_box
    objects:
      - {name: box_0, class: box, color: yellow, xy: [0.70, -0.12], yaw_deg: -35}
      - {name: can_0, class: can, color: red, xy: [0.70, -0.12], size: 0.9, on: box_0}
      - {name: bowl_0, class: bowl, color: white, xy: [0.55, 0.18]}
  two_boxes: &two_boxes
    objects:
      - {name: box_left, class: box, color: green, xy: [0.62, 0.25], yaw_deg: 10}
      - {name: box_right, class: box, color: green, xy: [0.64, -0.15], yaw_deg: -10}
      - {name: ball_0, class: ball, color: white, xy: [0.64, -0.15], size: 0.85, on: box_right}
      - {name: plate_0, class: plate, color: black, xy: [0.85, 0.05]}
  box_beside_bottle: &box_beside_bottle
    objects:
      - {name: box_0, class: box, color: orange, xy: [0.60, 0.00], yaw_deg: 0}
      - {name: bottle_0, class: bottle, color: blue, xy: [0.60, 0.105]}
      - {name: can_0, class: can, color: black, xy: [0.80, -0.22]}

episodes:
  - {id: ball-on-box-box, scene: *ball_on_box, command: "pick up the blue box", expect: null, expect_failure: blocked}
  - {id: ball-on-box-carton, scene: *ball_on_box, command: "could you hand me the carton", expect: null, expect_failure: blocked}
  - {id: ball-on-box-ball, scene: *ball_on_box, command: "grab the yellow ball", expect: ball_0}
  - {id: ball-on-box-mug, scene: *ball_on_box, command: "give me the red mug", expect: mug_0}
  - {id: can-on-box-box, scene: *can_on_box, command: "lift the yellow box", expect: null, expect_failure: blocked}
  - {id: can-on-box-can, scene: *can_on_box, command: "pass me the red can", expect: can_0}
  - {id: two-boxes-free, scene: *two_boxes, command: "pick up the box on the left", expect: box_left}
  - {id: two-boxes-loaded, scene: *two_boxes, command: "pick up the box on the right", expect: null, expect_failure: blocked}
  - {id: two-boxes-ball, scene: *two_boxes, command: "get me the white ball", expect: ball_0}
  - {id: box-beside-bottle, scene: *box_beside_bottle, command: "pick up the orange box", expect: box_0}
  - {id: box-beside-bottle-bottle, scene: *box_beside_bottle, command: "hand me the bottle", expect: bottle_0}
