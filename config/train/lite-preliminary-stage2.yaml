# Stage 2 of the preliminary lite model (see lite-preliminary.yaml), from its stage-1 weights.
# Adam rather than D-Adaptation SGD: D-Adapt grows its step by at most ×1.02 per step from
# d0 = 1e-6, so in a run of a few hundred steps it never reaches a useful learning rate (the
# released recipe runs 15 epochs). The full benchmark training keeps D-Adapt.
#   build/bin/ego3dpose train --config config/train/lite-preliminary-stage2.yaml --data DATA --out runs/lite-preliminary-s2
model: {preset: lite, variant: full}
train:
  stages: stage2
  init_checkpoint: runs/lite-preliminary/stage1.ckpt   # relative to the working folder (the repository)
  batch_size: 16
  seed: 1
  threads: 2
  device: cpu
  log_every: 20
  stage2: {niter: 3, niter_decay: 3, lr: 1.0e-3, optimizer: adam, max_steps: 180}
data:
  kind: dataset   # root: the dataset folder, from --data
