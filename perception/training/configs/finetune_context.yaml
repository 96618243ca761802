# The shipped backbone (finetune_all's) grown by a stride-16 context stage (192 channels, its
# projection starting at zero: it first computes what it did) and trained further on
# finetune_all's mix: after `make finetune-all`, `make finetune-context`, or
# `triangulang train --config perception/training/configs/finetune_context.yaml --stage
# finetune --stage calibrate`. Why: trained on for 1,150 more steps as it is, the 0.8 M
# backbone's loss stayed at 0.63-0.66 and its shifted-world mIoU at 0.37-0.38 (it was 0.37):
# it is out of capacity there, not of steps (perception/training/README.md).
name: finetune_context
out: runs/finetune_context
base: null
train_data: data/train
val_data: data/val
classes: all
seed: 0
threads: 2
ship: null
finetune:
  init: runs/finetune_all/finetune/sim_backbone.pt
  context_width: 192
  data: [data/train, data/wrist, data/shift, data/shift_shapes, data/shift_shapes_wrist]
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
