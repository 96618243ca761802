# The GASA decoder on the shared backbone and cache of the sim run (issue 18), its confidences
# trained on every query's own mask quality (perception/training/matching.py, quality
# every_query). `triangulang train --config perception/training/configs/decoder.yaml --stage
# decoder --stage calibrate [--out runs/dec/NAME] [--decoder-set ...] [--decoder-train-set ...]`
name: decoder
out: runs/dec/every_query
base: runs/sim
train_data: data/train
val_data: data/val
seed: 0
threads: 2
ship: null
decoder:
  config: sim
  overrides: {pix_dim: 60}  # as sim.yaml: backbone + mask prior + positional channels
  n_views: 4
  batch_size: 4
  frame_aug: 0.5
  val_every: 250
  quality: every_query
  train: {steps: 2000, lr: 3.0e-4, weight_decay: 0.01, warmup_steps: 100, ckpt_every: 250,
          log_every: 25}
