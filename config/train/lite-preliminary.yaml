# A short training run of the lite preset (full variant, B+PH+SM) on a 4,000-frame synthetic set,
# sized to finish in well under an hour on a 2-core CPU: the preliminary model shipped until the full
# benchmark training of docs/model-card.md replaces it.
#   build/bin/ego3dpose synth --out DATA --frames 4000 --seed 11
#   build/bin/ego3dpose train --config config/train/lite-preliminary.yaml --data DATA --out runs/lite-preliminary
model: {preset: lite, variant: full}
train:
  batch_size: 16
  seed: 1
  threads: 2
  device: cpu
  log_every: 20
  # Capped by steps: ~1.4 epochs of stage 1 and ~1 epoch of stage 2 (the full recipe is 10 + 15).
  stage1: {niter: 3, niter_decay: 2, lr: 1.0e-3, max_steps: 360}
  stage2: {niter: 3, niter_decay: 3, lr: 1.0, max_steps: 240}
data:
  kind: dataset   # root: the dataset folder, from --data
