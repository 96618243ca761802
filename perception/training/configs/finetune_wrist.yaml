# The shipped sim backbone (run `sim`, out runs/sim) trained further on the wrist viewpoints
# alone: `triangulang train --config perception/training/configs/finetune_wrist.yaml
# --stage finetune --stage calibrate` after the datagen of `make finetune-data`. Measured worse
# than the shipped backbone on the wrist rig (perception/training/README.md): not shipped.
name: finetune_wrist
out: runs/finetune_wrist
base: runs/sim
train_data: data/train
val_data: data/val
seed: 0
threads: 2
ship: null
# the rig world and wrist viewpoints (0.28-0.70 m) only, views up to 1.6x closer, a lower rate
finetune:
  data: [data/train, data/wrist]
  max_scenes: 1200        # of each folder
  val_data: [data/val_shift_wrist]
  zoom_max: 1.6
  p_zoom: 0.5
  sensor: false
  batch_size: 16
  phrases_per_image: 4
  aux_weight: 0.5
  crop: 96
  val_every: 500
  train: {steps: 2000, lr: 1.0e-4, weight_decay: 1.0e-4, warmup_steps: 100, ckpt_every: 250,
          log_every: 50}
