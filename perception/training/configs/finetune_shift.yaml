# The shipped sim backbone (run `sim`, out runs/sim) trained further on shifted worlds and wrist
# viewpoints: `triangulang train --config perception/training/configs/finetune_shift.yaml
# --stage finetune --stage calibrate` after the datagen of `make finetune-data`. Measured worse
# than the shipped backbone on the wrist rig (perception/training/README.md): not shipped.
name: finetune_shift
out: runs/finetune_shift
base: runs/sim
train_data: data/train
val_data: data/val
seed: 0
threads: 2
ship: null
# the rig world, wrist viewpoints (0.28-0.70 m), shifted worlds (clutter, appearance, lighting,
# D435 noise; not `shapes`: its novel classes stay held out) from the rig and from the wrist,
# views up to 2x closer, colour-sensor jitter
finetune:
  data: [data/train, data/wrist, data/shift, data/shift_wrist]
  max_scenes: 1200        # of each folder
  val_data: [data/val_shift_wrist]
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
