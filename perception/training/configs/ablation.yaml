# Decoder ablations on the shared backbone and cache of the sim run (equal, shorter budget).
# Per variant: triangulang train --config perception/training/configs/ablation.yaml
#   --stage decoder --out runs/abl/<name> [--decoder-set kernel=none] ...
name: ablation
out: runs/abl/full
base: runs/sim
train_data: data/train
val_data: data/val
seed: 0
threads: 1
ship: null
decoder:
  config: sim
  overrides: {pix_dim: 60}  # as sim.yaml: backbone + mask prior + positional channels
  n_views: 4
  batch_size: 4
  frame_aug: 0.5
  val_every: 1000
  train: {steps: 1000, lr: 3.0e-4, weight_decay: 0.01, warmup_steps: 100, ckpt_every: 250,
          log_every: 25}
