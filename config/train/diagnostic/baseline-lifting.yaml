# Diagnostic, not a model to ship: the baseline's stage 2 trained and validated on the *target*
# heatmaps (train.stage2.heatmaps: ground_truth), so its validation MPJPE per epoch measures the
# lifting network alone, with perfect 2D (docs/results.md, "Why the targets are not met").
# Otherwise config/train/benchmark/baseline.yaml, with four stage-2 epochs at a constant rate:
#   build/bin/ego3dpose train --config config/train/diagnostic/baseline-lifting.yaml \
#     --data BENCH --out runs/diagnostic/baseline-lifting
# Measured: 181.2, 157.7, 145.3, 134.6 mm after epochs 1-4 (61 min on one core, shared).
model:
  preset: lite
  variant: baseline
  normalisation: {pose_unit_m: 1.0}
  heatmap: {decoder_batchnorm: true}
losses: {mpjpe: 10.0}
train:
  stages: stage2
  batch_size: 16
  seed: 1
  threads: 1
  device: cpu
  log_every: 25
  # No auto-restart: with decoder_batchnorm the maps leave zero within ~100 steps.
  stage1: {niter: 1, niter_decay: 1, lr: 1.0e-3, auto_restart: false}
  # Adam: D-Adaptation SGD grows its step by at most 1.02x per step and needs far more steps.
  stage2: {heatmaps: ground_truth, optimizer: adam, niter: 4, niter_decay: 0, lr: 1.0e-3}
# The dataset's folder is not named here: pass it with --data.
data:
  kind: dataset
