# Stage 1 of the shipped model, continued (issue 15): the benchmark's stage 1 (2 epochs,
# config/train/benchmark/full.yaml, as in the 2026-12-17 model; scripts/train_shipped_model.sh
# takes it from git history, since models/ego3dpose-lite.ckpt is now the result) trained further on sub-pixel
# joint heatmap targets (model.heatmap.subpixel_targets: each map centred on the joint's exact
# position instead of its 64x64 cell). Adam with a fresh state: a short warm-up, then cosine
# decay to 1 % over max_steps (2,400: the shipped model's run, on the benchmark's and a second
# render's training splits, scripts/train_shipped_model.sh). Both cores for libtorch, one loader
# thread.
#   build/bin/ego3dpose train --config config/train/stage1-subpixel.yaml --data DATASET --out RUN
# Then the lifter on top of it (config/train/lifter.yaml with
# --set train.init_checkpoint=RUN/stage1.ckpt).
model:
  preset: lite
  variant: full
  normalisation: {pose_unit_m: 1.0}
  heatmap: {decoder_batchnorm: true, subpixel_targets: true}
  lifter: {enabled: true, hidden: 512, blocks: 2, dropout: 0.1, peak_window: 2, ray_grid: 65}
train:
  stages: stage1
  init_checkpoint: ../../models/ego3dpose-lite.ckpt   # relative to this file
  batch_size: 16
  seed: 3
  threads: 2
  loader_threads: 1
  log_every: 25
  stage1: {niter: 3, niter_decay: 0, lr: 5.0e-4, max_steps: 2400, auto_restart: false,
           schedule: cosine, warmup_steps: 100, final_lr_fraction: 0.01}
data:
  kind: dataset
