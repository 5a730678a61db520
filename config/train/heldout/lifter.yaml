# The held-out-motion benchmark's lifter (config/synth/benchmark-heldout.yaml, issue 34): the
# shipped lifter recipe (config/train/lifter.yaml) with its motion samples planned from this
# benchmark's training split, so no unseen take reaches the lifter in any form (motion samples,
# limb swaps, the error model and the real keypoints are all of training-split sequences), on
# the stage 1 of config/train/heldout/stage1-scratch.yaml:
#   build/bin/ego3dpose train --config config/train/heldout/lifter.yaml \
#     --data /work/datasets/heldout-27k --out RUN --init STAGE1_RUN/stage1.ckpt
model:
  preset: lite
  variant: full
  normalisation: {pose_unit_m: 1.0}
  heatmap: {decoder_batchnorm: true}
  lifter: {enabled: true, hidden: 512, blocks: 2, dropout: 0.1, peak_window: 2, ray_grid: 65,
           mirror_average: true, history: 8, history_interval_s: 0.0666667}
train:
  stages: lifter
  lifter:
    steps: 10000
    batch_size: 256
    lr: 1.0e-3
    final_lr_fraction: 0.01
    warmup_steps: 300
    real_fraction: 0.25
    validate_every: 1000
    log_every: 500
    seed: 1
    threads: 1
data:
  keypoints_every: 1       # the temporal lifter reads consecutive frames: all of them
motion:
  synth_config: ../../synth/benchmark-heldout.yaml
  seed: 2027               # the benchmark's synth seed: the same subjects and motion split
  first_sequence: 1000000  # the benchmark renders sequences 0..674
  pool_size: 200000
  threads: 1
  errors_from: train       # whose stage-1 errors the simulated samples copy
  limb_swap: 0.5           # share of sequences with limbs from another training sequence
  bone_noise_rad: 0.1      # bone-direction noise on top of the synth config's noise_rad
