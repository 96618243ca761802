# The shipped sim backbone (run `sim`, out runs/sim) trained further on every shifted world it
# can see in a datagen folder, the shapes axis's novel classes (banana, apple, pear, glass,
# canister, sponge, car, shaker) as trained classes (`classes: all`), with the easy world and
# the wrist viewpoints kept in the mix: `make finetune-all`, or after its datagen
# `triangulang train --config perception/training/configs/finetune_all.yaml --stage finetune
# --stage calibrate`.
name: finetune_all
out: runs/finetune_all
base: runs/sim
train_data: data/train
val_data: data/val
classes: all
seed: 0
threads: 2
ship: null
# the rig world, wrist viewpoints, shifted worlds without the novel classes (data/shift) and
# with them, from the rig (data/shift_shapes) and from the wrist (data/shift_shapes_wrist);
# views up to 2x closer, colour-sensor jitter (the D435 model's exposure, white balance, noise)
finetune:
  data: [data/train, data/wrist, data/shift, data/shift_shapes, data/shift_shapes_wrist]
  max_scenes: 1200        # of each folder
  val_data: [data/val_shift_shapes, data/val_shift_wrist]
  # the presence threshold fitted on the shifted training worlds too, not the easy one alone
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
