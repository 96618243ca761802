# The embedded sim perception model (issue 5): `triangulang train --config <this file>`.
# Data first: `triangulang datagen --scenes 2400 --views 8 --seed 0 --out data/train` and
# `... --scenes 300 --seed 1000000 --out data/val`.
name: sim
out: runs/sim
train_data: data/train
val_data: data/val
seed: 0
threads: 2
ship: perception/checkpoints
pretrain:
  widths: [16, 32, 64, 128]
  batch_size: 16          # views per step; each with 4 phrases (the image path runs once)
  phrases_per_image: 4
  aux_weight: 0.5         # dense class + colour cross-entropy on every pixel
  max_scenes: 2400
  crop: 96
  val_every: 1000
  train: {steps: 7000, lr: 1.0e-3, weight_decay: 1.0e-4, warmup_steps: 200, ckpt_every: 250,
          log_every: 50}
cache:
  max_scenes: 1200
  val_scenes: 300
decoder:
  config: sim
  # 32 backbone + 1 backbone mask logit (a prior the queries refine) + 27 positional channels
  overrides: {pix_dim: 60}
  n_views: 4
  batch_size: 4
  frame_aug: 0.5
  val_every: 1000
  train: {steps: 4000, lr: 3.0e-4, weight_decay: 0.01, warmup_steps: 150, ckpt_every: 250,
          log_every: 50}
