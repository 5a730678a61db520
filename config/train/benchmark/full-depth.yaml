# Benchmark training of the lite preset, variant "full" with PE maps "depth" (Table 5),
# at the equal budget of docs/results.md:
# stage 1 two epochs of the 21,920 training frames (2 x 1,370 steps; the second at half rate),
# stage 2 one epoch (1,370 steps; max_steps 1500 does not bind), batch 16. One thread, so that
# two variants train side by side:
#   scripts/train_benchmark.sh full-depth
#   (or: ego3dpose train --config THIS --data BENCH --out DIR)
# decoder_batchnorm: from scratch the reference's plain decoder dies (all ReLUs of conv_up1 off,
# constant maps) within a few hundred steps; BatchNorm there keeps it alive (docs/results.md).
# Poses are in metres (pose_unit_m 1) with lambda_mpjpe 10: the reference's loss values exactly
# (0.1 x MPJPE in cm), but the decoder's outputs are ~0.5 instead of ~50, which a from-scratch
# decoder reaches in hundreds of Adam steps instead of tens of thousands (docs/results.md).
model:
  preset: lite
  variant: full
  pe_representation: depth
  normalisation: {pose_unit_m: 1.0}
  heatmap: {decoder_batchnorm: true}
losses: {mpjpe: 10.0}
train:
  batch_size: 16
  seed: 1
  threads: 1
  device: cpu
  log_every: 25
  # No auto-restart: with decoder_batchnorm the maps leave zero within ~100 steps.
  stage1: {niter: 1, niter_decay: 1, lr: 1.0e-3, auto_restart: false}
  # Adam: D-Adaptation SGD grows its step by at most 1.02x per step and needs far more steps.
  # Cosine per step, after a short warm-up, down to 1 % of lr at the stage's last step: the
  # lambda schedule never decays with niter_decay 0 (issue 15).
  stage2: {optimizer: adam, niter: 1, niter_decay: 0, lr: 1.0e-3, max_steps: 1500,
           schedule: cosine, warmup_steps: 50, final_lr_fraction: 0.01}
# The dataset's folder is not named here: pass it with --data (scripts/train_benchmark.sh does).
data:
  kind: dataset
