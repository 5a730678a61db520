# The model shipped until 2026-12-25 (`git show 6666660:scripts/train_shipped_model.sh`): its stage 1 (scripts/train_shipped_model.sh, docs/model-card.md): trained from
# scratch on the never-repeating stream of rendered frames alone (data.stream, as
# config/train/stage1-stream.yaml), in one warm-up and cosine schedule. It replaced a stage 1 that
# took 92 minutes of a 2026-12-12 two-stage run and 64 of a streamed continuation. 16,000 steps
# of batch 16 took 2 h 1 min of both cores at 34-37 samples/s (2 libtorch threads, one rendering
# loader thread); the run writes RUN/last.ckpt after each 1,600-step epoch, and the same command
# resumes from it:
#   build/bin/ego3dpose train --config config/train/stage1-stream-scratch.yaml --data BENCHMARK \
#     --out RUN
model:
  preset: lite
  variant: full
  normalisation: {pose_unit_m: 1.0}
  heatmap: {decoder_batchnorm: true, subpixel_targets: true}
  lifter: {enabled: true, hidden: 512, blocks: 2, dropout: 0.1, peak_window: 2, ray_grid: 65}
train:
  stages: stage1
  batch_size: 16
  seed: 11
  threads: 2
  loader_threads: 1        # renders the next batches while a step runs
  log_every: 25
  stage1: {niter: 10, niter_decay: 0, lr: 1.0e-3, auto_restart: false,
           schedule: cosine, warmup_steps: 300, final_lr_fraction: 0.01}
data:
  kind: dataset
  stream:
    synth_config: ../synth/benchmark.yaml
    seed: 2027               # the benchmark's: its subjects and motion split
    first_sequence: 2000000  # beyond the rendered sequences and the shipped stream's
    samples_per_epoch: 25600 # 1,600 steps: validation and a resume point after each
