# Stage 1 continued on a never-repeating stream of both looks (config/synth/mixed-bodies.yaml:
# each new training-split sequence of the benchmark's plan drawn with mesh bodies or capsules,
# half and half), so the heatmap networks learn human-looking bodies without forgetting the
# capsules. The model shipped until 2026-12-25 (`git show 6666660:scripts/train_shipped_model.sh`): its step 3 (scripts/train_shipped_model.sh), from the stage 1 of
# step 2; validation (and the rig check) use the dataset given with --data:
#   build/bin/ego3dpose train --config config/train/stage1-stream-mixed.yaml --data BENCHMARK \
#     --out RUN --init STAGE1.ckpt
# 8,000 steps of batch 16: 88 min on 2 cores (24 samples/s; mesh bodies render at about a
# quarter of the capsules' rate). To continue the shipped model itself (its lifter reads a
# history) add --set model.lifter.history=8 --set model.lifter.history_interval_s=0.0666667.
model:
  preset: lite
  variant: full
  normalisation: {pose_unit_m: 1.0}
  heatmap: {decoder_batchnorm: true, subpixel_targets: true}
  lifter: {enabled: true, hidden: 512, blocks: 2, dropout: 0.1, peak_window: 2, ray_grid: 65}
train:
  stages: stage1
  batch_size: 16
  seed: 5
  threads: 2
  loader_threads: 1        # renders the next batches while a step runs
  log_every: 25
  stage1: {niter: 10, niter_decay: 0, lr: 5.0e-4, auto_restart: false,
           schedule: cosine, warmup_steps: 100, final_lr_fraction: 0.01}
data:
  kind: dataset
  stream:
    synth_config: ../synth/mixed-bodies.yaml
    seed: 2027               # the benchmark's: its subjects and motion split
    first_sequence: 1000000  # beyond the rendered sequences and step 2's stream (2,000,000 on)
    samples_per_epoch: 12800 # 800 steps: validation and a resume point after each
