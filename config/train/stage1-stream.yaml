# Stage 1 continued on a never-repeating stream of rendered frames (data.stream,
# app/rendered_stream.hpp): every training sample is a new frame of a new training-split sequence
# of the benchmark's synth config and seed, planned beyond the rendered dataset's sequences, so
# stage 1 never sees an image twice. Sub-pixel targets, Adam with a fresh state, warm-up then
# cosine decay to 1 %. Validation (and the rig check) use the dataset given with --data.
# The model shipped until 2026-12-25 (`git show 6666660:scripts/train_shipped_model.sh`): its recipe (the recipe then) starts it from the 2026-12-17
# model's stage 1:
#   build/bin/ego3dpose train --config config/train/stage1-stream.yaml --data BENCHMARK --out RUN \
#     --set train.init_checkpoint=STAGE1.ckpt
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
  seed: 5
  threads: 2
  loader_threads: 1        # renders the next batches while a step runs
  log_every: 25
  stage1: {niter: 8, niter_decay: 0, lr: 5.0e-4, auto_restart: false,
           schedule: cosine, warmup_steps: 100, final_lr_fraction: 0.01}
data:
  kind: dataset
  stream:
    synth_config: ../synth/benchmark.yaml
    seed: 2027               # the benchmark's: its subjects and motion split
    first_sequence: 1000000  # the benchmark renders sequences 0..674
    samples_per_epoch: 12800 # 800 steps (8 epochs, 6,400 steps): validation and a resume point after each
