# Stage 1 of the held-out-motion benchmark's model (config/synth/benchmark-heldout.yaml, issue
# 34): from scratch on a never-repeating stream of the benchmark's training split with capsule
# bodies, so it never sees an unseen take; the looks are learnt after it, by continuing on
# streams of them. The shipped recipe's first step (config/train/stage1-stream-scratch.yaml):
# one warm-up and cosine over 10 epochs of 1,600 steps of batch 16; RUN/last.ckpt after each
# epoch, and the same command resumes from it:
#   build/bin/ego3dpose train --config config/train/heldout/stage1-scratch.yaml \
#     --data /work/datasets/heldout-27k --out RUN
model:
  preset: lite
  variant: full
  normalisation: {pose_unit_m: 1.0}
  heatmap: {decoder_batchnorm: true, subpixel_targets: true}
  lifter: {enabled: true, hidden: 512, blocks: 2, dropout: 0.1, peak_window: 2, ray_grid: 65,
           mirror_average: true, history: 8, history_interval_s: 0.0666667}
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
    synth_config: ../../synth/benchmark-heldout.yaml
    seed: 2027               # the benchmark's: its subjects and motion split
    first_sequence: 2000000  # beyond the rendered sequences
    samples_per_epoch: 25600 # 1,600 steps: validation and a resume point after each
