# A hand-written cluttered table: the scene-file fields of the out-of-distribution world.
# Objects may touch (footprints meet, never overlap); `on: NAME` rests an object on a plate,
# in a bowl or on a box (physics settles it before the first capture); `rgb` is a shade of
# the colour name (sim/appearance.py), `finish` matte|glossy, `pattern` plain|stripes|two_tone,
# `shape` scales shape parameters within the class's `variation` (scenes/objects.yaml).
# `sensor` asks for the D435 model of sim/sensor.py on every capture (true = its defaults).
base: tabletop.yaml
name: tabletop_cluttered

sensor:
  depth: true
  color: true
  calibration: {trans_m: 0.003, rot_deg: 0.3}

objects:
  - {name: plate_0, class: plate, color: white, xy: [0.62, 0.22]}
  - {name: apple_0, class: apple, color: red, xy: [0.64, 0.21], on: plate_0}
  - {name: box_0, class: box, color: green, xy: [0.75, -0.12], yaw_deg: 20, shape: {length: 1.2}}
  - {name: cube_0, class: cube, color: blue, xy: [0.75, -0.12], size: 0.8, on: box_0}
  - {name: mug_0, class: mug, color: red, xy: [0.52, -0.05], yaw_deg: 200,
     rgb: [0.62, 0.07, 0.06], pattern: stripes, shape: {height: 1.15}}
  - {name: mug_1, class: mug, color: red, xy: [0.52, 0.07], yaw_deg: 160, finish: glossy}
  - {name: bottle_0, class: bottle, color: blue, xy: [0.83, 0.20], pattern: two_tone}
  - {name: banana_0, class: banana, color: yellow, xy: [0.62, -0.30], yaw_deg: 15}
  - {name: glass_0, class: glass, color: white, xy: [0.83, 0.06]}
  - {name: bowl_0, class: bowl, color: orange, xy: [0.47, 0.30]}
  - {name: ball_0, class: ball, color: purple, xy: [0.47, 0.30], size: 0.9, on: bowl_0}
  - {name: phone_0, class: phone, color: black, xy: [0.85, -0.30], yaw_deg: 80}
