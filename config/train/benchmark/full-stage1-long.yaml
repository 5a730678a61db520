# Stage 1 of the full variant for up to ten epochs (resumable: rerun the same command to go on):
# the longer run docs/results.md asks for, to see whether the heatmaps leave the zero plateau.
#   build/bin/ego3dpose train --config config/train/benchmark/full-stage1-long.yaml --out runs/benchmark/full-stage1-long
# Poses are in metres (pose_unit_m 1) with lambda_mpjpe 10: the reference's loss values exactly
# (0.1 x MPJPE in cm), but the decoder's outputs are ~0.5 instead of ~50, which a from-scratch
# decoder reaches in hundreds of Adam steps instead of tens of thousands (docs/results.md).
model: {preset: lite, variant: full, normalisation: {pose_unit_m: 1.0}}
losses: {mpjpe: 10.0}
train:
  batch_size: 16
  seed: 1
  threads: 2
  device: cpu
  log_every: 25
  stages: stage1
  # No auto-restart: on this budget a restart costs more than the plateau it escapes.
  stage1: {niter: 8, niter_decay: 2, lr: 1.0e-3, auto_restart: false}
  # Adam: D-Adaptation SGD grows its step by at most 1.02x per step and needs far more steps.
  stage2: {optimizer: adam, niter: 1, niter_decay: 0, lr: 1.0e-3, max_steps: 1000}
data:
  kind: dataset
  root: /work/datasets/bench-27k
