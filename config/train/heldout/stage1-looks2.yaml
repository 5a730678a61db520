# Stage 1 of the held-out-motion benchmark's model, third step (issue 34; the shipped model's,
# docs/model-card.md): stage1-looks.yaml's stage 1 continued for 5 more epochs of 800 steps on new
# sequences of every look (the stream from sequence 1,100,000, beyond the second step's), Adam 3e-4
# with a cosine decay to 1 %. On the validation split of every look it took the lifter's MPJPE
# 116.7 → 115.2 mm and 124.4 → 123.7 mm on mesh bodies (the mean of told nothing and told down and
# height), and left the capsules' within 0.2 mm (docs/results.md "The held-out model in every
# look"). RUN/last.ckpt after each epoch; the same command resumes from it:
#   build/bin/ego3dpose train --config config/train/heldout/stage1-looks2.yaml \
#     --data /work/datasets/heldout-27k --out RUN --init LOOKS_RUN/stage1.ckpt --nproc 2 \
#     --set train.threads=1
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
  seed: 6
  threads: 2
  loader_threads: 1        # renders the next batches while a step runs
  log_every: 25
  stage1: {niter: 5, niter_decay: 0, lr: 3.0e-4, auto_restart: false,
           schedule: cosine, warmup_steps: 100, final_lr_fraction: 0.01}
data:
  kind: dataset
  stream:
    synth_config: ../../synth/benchmark-heldout-looks.yaml
    seed: 2027               # the benchmark's: its subjects and motion split
    first_sequence: 1100000  # beyond the second step's stream (1,000,000 + 3,200 sequences)
    samples_per_epoch: 12800 # 800 steps: validation and a resume point after each
