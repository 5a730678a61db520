# Stage 1 of the held-out-motion benchmark's model, continued on poses that no training motion
# holds (issue 34: the unseen takes are lost mostly in the arms, and stage 1's 2D is the gap).
# The shipped stage 1 (stage1-looks2.yaml's) for 6 more epochs of 800 steps on new sequences of
# every look, a share of them with arms on random smooth paths through their reach
# (random_arms, sim::with_random_arms) or with limbs of another training sequence (limb_swap);
# Adam 3e-4 with a cosine decay to 1 %. RUN/last.ckpt after each epoch; the same command
# resumes from it:
#   build/bin/ego3dpose train --config config/train/heldout/stage1-arms.yaml \
#     --data /work/datasets/heldout-27k --out RUN --init LOOKS2_RUN/stage1.ckpt --nproc 2 \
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
  seed: 7
  threads: 2
  loader_threads: 1        # renders the next batches while a step runs
  log_every: 25
  stage1: {niter: 6, niter_decay: 0, lr: 3.0e-4, auto_restart: false,
           schedule: cosine, warmup_steps: 100, final_lr_fraction: 0.01}
data:
  kind: dataset
  stream:
    synth_config: ../../synth/benchmark-heldout-looks.yaml
    seed: 2027               # the benchmark's: its subjects and motion split
    # Each sample reserves 8 sequences, so stage1-looks.yaml's 128,000 samples from 1,000,000
    # reach sequence 2,024,000 (and stage1-looks2.yaml's lay inside them): start beyond both.
    first_sequence: 3000000
    samples_per_epoch: 12800 # 800 steps: validation and a resume point after each
    random_arms: 0.35        # share of sequences with one or both arms on random paths
    limb_swap: 0.25          # share with the legs, arms or one arm of another training sequence
