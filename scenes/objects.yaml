# Object vocabulary: colours and classes the scenes may use (sim/objects.py builds the shapes).
#
# colors.<name>.rgb: linear RGB in [0, 1]; synonyms: words perception may map to this colour.
# held_out (colours and classes): the synonyms that no training query uses and the validation
#   split tests (perception/training/vocab.py); by default the first synonym.
#   Orange and green hold none out. Their first synonyms were *amber* and *lime*, and neither
#   names one of these eight colours by the references (benchmarks/colour_words_check.py):
#   WordNet 3.0 calls amber "a deep yellow color" (the gloss of gold, which we call yellow),
#   the xkcd colour survey puts it between orange and yellow (CIEDE2000 21.4 vs 24.0); WordNet
#   has no colour sense of lime, and the survey puts it nearer yellow than green (14.8 vs 22.2).
#   Labelled orange and green, their queries tested a coin flip, so they are no synonyms here.
# classes.<name>:
#   synonyms: words perception may map to this class.
#   mass_kg: total mass at size 1.0 (scales with size**3).
#   size_range: allowed values of an object's optional `size` (uniform scale of the shape).
#   shape: builder parameters at size 1.0 [m] (see the builder of that class in sim/objects.py).
#   grasp: a top-down grasp that lifts it (checked in tests/sim with the project gripper), at
#     size 1.0 (scale with size): TCP (fingertip centre) at height_m above the table top, over
#     the object centre, closing across width_m: `body` = across the object (the bottle: its
#     neck); `rim` = pinch the wall (thickness width_m) at radius_m from the centre, fingers
#     closing radially. The palm sits 0.046 m behind the fingertips, so
#     height_m >= object height - 0.040. Widths stay below 0.080 m over the size_range.

colors:
  red:    {rgb: [0.80, 0.08, 0.08], synonyms: [crimson, scarlet, ruby, cherry]}
  green:  {rgb: [0.10, 0.65, 0.15], synonyms: [emerald, olive], held_out: []}
  blue:   {rgb: [0.10, 0.25, 0.85], synonyms: [navy, azure, cobalt, sky blue]}
  yellow: {rgb: [0.95, 0.85, 0.10], synonyms: [golden, lemon, gold]}
  orange: {rgb: [0.95, 0.50, 0.05], synonyms: [tangerine], held_out: []}
  purple: {rgb: [0.50, 0.15, 0.65], synonyms: [violet, magenta, lilac, lavender]}
  white:  {rgb: [0.92, 0.92, 0.90], synonyms: [ivory, cream, snow]}
  black:  {rgb: [0.06, 0.06, 0.07], synonyms: [dark, ebony, charcoal, jet]}

classes:
  mug:
    synonyms: [cup, coffee mug, coffee cup, teacup, tea cup]
    mass_kg: 0.30
    size_range: [0.9, 1.1]
    # 64 mm body (70 mm at the largest size): a 2F-85 then keeps >= 7 mm of slack per side,
    # so centroid errors of a few mm still close on the body, not the rim
    shape: {radius: 0.032, height: 0.090, wall: 0.005, bottom: 0.008,
            handle_reach: 0.024, handle_height: 0.055, handle_radius: 0.0055}
    grasp: {mode: body, width_m: 0.064, height_m: 0.060}
  bowl:
    synonyms: [dish, basin, cereal bowl, soup bowl]
    mass_kg: 0.25
    size_range: [0.9, 1.1]
    shape: {radius_base: 0.048, radius_top: 0.066, height: 0.060, wall: 0.006, bottom: 0.008}
    grasp: {mode: rim, width_m: 0.006, height_m: 0.040, radius_m: 0.060}
  cube:
    synonyms: [block, cuboid block, dice, square block]
    mass_kg: 0.10
    size_range: [0.8, 1.3]
    shape: {edge: 0.050}
    grasp: {mode: body, width_m: 0.050, height_m: 0.025}
  ball:
    synonyms: [sphere, orb, tennis ball]
    mass_kg: 0.06
    size_range: [0.85, 1.15]
    shape: {radius: 0.033}
    grasp: {mode: body, width_m: 0.066, height_m: 0.033}
  bottle:
    synonyms: [flask, water bottle, jar]
    mass_kg: 0.40
    size_range: [0.9, 1.1]
    shape: {radius: 0.032, body_height: 0.150, shoulder_radius: 0.022, shoulder_height: 0.030,
            neck_radius: 0.013, neck_height: 0.035, cap_radius: 0.015, cap_height: 0.015}
    grasp: {mode: body, width_m: 0.030, height_m: 0.190}   # across the neck: the palm clears the cap
  can:
    synonyms: [tin, soda can, tin can, soup can]
    mass_kg: 0.35
    size_range: [0.9, 1.1]
    shape: {radius: 0.033, height: 0.122}
    grasp: {mode: body, width_m: 0.066, height_m: 0.085}
  plate:
    synonyms: [saucer, dish plate, platter]
    mass_kg: 0.35
    size_range: [0.9, 1.05]
    shape: {radius_base: 0.087, radius_top: 0.098, height: 0.030, wall: 0.006, bottom: 0.007}
    grasp: {mode: rim, width_m: 0.006, height_m: 0.014, radius_m: 0.091}
  box:
    synonyms: [carton, package, crate, tea box]
    mass_kg: 0.15
    size_range: [0.85, 1.15]
    shape: {length: 0.120, width: 0.068, height: 0.060}
    grasp: {mode: body, width_m: 0.068, height_m: 0.040}

# Per-instance shape variation (the `shapes` shift axis, sim/shift.py): an object's optional
# `shape` field scales some shape parameters of its class by factors within `variation`
# (on top of `size`). Ranges keep every instance within the 2F-85's grasp (widths below
# 0.080 m at the largest size) and realistic: taller and squatter mugs, longer handles, wider
# bowls, taller cans, longer or flatter boxes.
variation:
  mug: {radius: [0.92, 1.06], height: [0.85, 1.2], handle_reach: [0.7, 1.3],
        handle_height: [0.8, 1.15]}
  bowl: {radius_top: [0.92, 1.1], height: [0.8, 1.25]}
  bottle: {radius: [0.92, 1.05], body_height: [0.8, 1.15], neck_height: [0.85, 1.3]}
  can: {radius: [0.94, 1.05], height: [0.75, 1.25]}
  box: {length: [0.8, 1.3], width: [0.8, 1.0], height: [0.8, 1.3]}
  plate: {radius_top: [0.96, 1.04], height: [0.8, 1.2]}

# Classes outside the trained world (never in the training data, not drawn by `classes: all`):
# the `shapes` shift axis brings them to the table and the benchmark names them. Same schema
# as `classes`; their words are real words the ground truth reads, the shipped perception was
# never trained on them.
novel_classes:
  banana:
    synonyms: [plantain]
    mass_kg: 0.12
    size_range: [0.9, 1.1]
    shape: {radius: 0.018, length: 0.17, bend: 0.9}   # an arc of 4 capsules, bend [rad]
    grasp: {mode: body, width_m: 0.036, height_m: 0.020}
  apple:
    synonyms: [crab apple]
    mass_kg: 0.18
    size_range: [0.9, 1.05]
    shape: {radius: 0.037, stem_radius: 0.003, stem_height: 0.012}
    grasp: {mode: body, width_m: 0.074, height_m: 0.037}
  pear:
    synonyms: [bartlett pear]
    mass_kg: 0.17
    size_range: [0.9, 1.1]
    shape: {radius: 0.033, top_radius: 0.022, top_height: 0.030}
    grasp: {mode: body, width_m: 0.066, height_m: 0.033}
  glass:
    synonyms: [tumbler, drinking glass]
    mass_kg: 0.22
    size_range: [0.9, 1.1]
    shape: {radius_base: 0.030, radius_top: 0.035, height: 0.110, wall: 0.004, bottom: 0.008}
    grasp: {mode: body, width_m: 0.066, height_m: 0.060}
  canister:
    synonyms: [tub, caddy, tea caddy]
    mass_kg: 0.35
    size_range: [0.9, 1.05]
    shape: {radius: 0.035, height: 0.085, lid_radius: 0.037, lid_height: 0.018}
    grasp: {mode: body, width_m: 0.070, height_m: 0.050}
  sponge:
    synonyms: [scrubber, kitchen sponge]
    mass_kg: 0.03
    size_range: [0.9, 1.1]
    shape: {length: 0.095, width: 0.062, height: 0.034}
    grasp: {mode: body, width_m: 0.062, height_m: 0.020}
  car:
    synonyms: [toy car, model car]
    mass_kg: 0.10
    size_range: [0.9, 1.1]
    shape: {length: 0.11, width: 0.050, body_height: 0.024, clearance: 0.008,
            cabin_length: 0.05, cabin_height: 0.018, wheel_radius: 0.012, wheel_width: 0.008}
    grasp: {mode: body, width_m: 0.050, height_m: 0.026}
  shaker:
    synonyms: [salt shaker, pepper shaker, pepper pot]
    mass_kg: 0.12
    size_range: [0.9, 1.1]
    shape: {radius: 0.020, height: 0.075}
    grasp: {mode: body, width_m: 0.040, height_m: 0.050}

# Objects outside every vocabulary: no word names them, no command may pick them. The `clutter`
# axis scatters a few on the table.
distractors:
  phone: {mass_kg: 0.17, size_range: [0.95, 1.05], shape: {length: 0.150, width: 0.072, height: 0.009}}
  remote: {mass_kg: 0.12, size_range: [0.95, 1.05], shape: {length: 0.170, width: 0.045, height: 0.022}}
  stapler: {mass_kg: 0.30, size_range: [0.95, 1.05], shape: {length: 0.150, width: 0.036, height: 0.050}}
