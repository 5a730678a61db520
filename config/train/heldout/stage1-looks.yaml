# Stage 1 of the held-out-motion benchmark's model, second step (issue 34): continued from the
# capsule stage 1 of stage1-scratch.yaml on a never-repeating stream of the benchmark's training
# split in every look (config/synth/benchmark-heldout-looks.yaml: MakeHuman people in clothes,
# the glTF meshes and capsules; photographs on floors and walls; motion blur, sensor noise and
# exposure drift), as the shipped recipe continued on both looks (stage1-stream-mixed.yaml):
# Adam 5e-4, cosine to 1 % over 10 epochs of 800 steps of batch 16; RUN/last.ckpt after each
# epoch, and the same command resumes from it:
#   build/bin/ego3dpose train --config config/train/heldout/stage1-looks.yaml \
#     --data /work/datasets/heldout-27k --out RUN --init SCRATCH_RUN/stage1.ckpt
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
  seed: 5
  threads: 2
  loader_threads: 1        # renders the next batches while a step runs
  log_every: 25
  stage1: {niter: 10, niter_decay: 0, lr: 5.0e-4, auto_restart: false,
           schedule: cosine, warmup_steps: 100, final_lr_fraction: 0.01}
data:
  kind: dataset
  stream:
    synth_config: ../../synth/benchmark-heldout-looks.yaml
    seed: 2027               # the benchmark's: its subjects and motion split
    first_sequence: 1000000  # beyond the rendered sequences and the first step's stream
    samples_per_epoch: 12800 # 800 steps: validation and a resume point after each
