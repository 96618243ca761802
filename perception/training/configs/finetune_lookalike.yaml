# The shipped context backbone trained further with lookalike absent phrases (a quarter of the
# phrases name a class absent from the scene that the backbone confuses with a visible object:
# perception/training/lookalikes.py), on finetune_context's mix: `make finetune-lookalike`, or
# `triangulang train --config perception/training/configs/finetune_lookalike.yaml --stage
# finetune --stage calibrate`. Why: on shifted validation views its class phrases' masks were
# most probable on an object of their own class for 47% of the objects (glass 14%, mug 61%).
name: finetune_lookalike
out: runs/finetune_lookalike
base: null
train_data: data/train
val_data: data/val
classes: all
seed: 0
threads: 2
ship: null
finetune:
  init: runs/finetune_context/finetune/sim_backbone.pt
  hard_absent: 0.25
  # the shapes folders twice: their novel classes are seen in two of the five folders
  data: [data/train, data/wrist, data/shift, data/shift_shapes, data/shift_shapes_wrist,
         data/shift_shapes, data/shift_shapes_wrist]
  max_scenes: 1200        # of each folder
  val_data: [data/val_shift_shapes, data/val_shift_wrist]
  calibrate_data: [data/shift_shapes]
  zoom_max: 2.0
  p_zoom: 0.5
  sensor: true
  batch_size: 16
  phrases_per_image: 4
  aux_weight: 0.5
  crop: 96
  val_every: 500
  train: {steps: 3000, lr: 3.0e-4, weight_decay: 1.0e-4, warmup_steps: 100, ckpt_every: 250,
          log_every: 50}
