# The model shipped until 2026-12-25 (`git show 6666660:scripts/train_shipped_model.sh`): its recipe (docs/model.md "Geometric lifting", docs/model-card.md): the
# benchmark's trained stage 1 (the heatmap network of models/ego3dpose-lite.ckpt, frozen) and the
# geometric lifter, trained on
# - simulated keypoints: sequences planned from motion capture exactly as `synth` plans them (the
#   benchmark's synth config and seed, sequence indices far beyond the rendered ones, training
#   split only), half of them with their legs, arms or one arm taken from another training
#   sequence, every bone's direction jittered (pose augmentation: motion.limb_swap,
#   motion.bone_noise_rad), each drawn sample given stage-1-like 2D errors from stage 1's measured
#   errors on the training split's keypoints (KeypointErrorModel, motion.errors_from: errors
#   measured on validation made validation look ~5 mm better than it is);
# - stage 1's real keypoints on the benchmark's training split (real_fraction of each batch),
# and chosen on stage 1's real keypoints of the validation split. Keypoints are computed once
# into <out>/keypoints/ (or data.keypoints_dir) when missing.
#   build/bin/ego3dpose train --config config/train/lifter.yaml --data DATASET --out runs/lifter
model:
  preset: lite
  variant: full
  normalisation: {pose_unit_m: 1.0}
  heatmap: {decoder_batchnorm: true}
  # history: the temporal lifter reads the 8 frames before the current one as well, 1/15 s apart
  # (the benchmark's 30 fps, every 2nd frame; docs/model.md "Temporal lifting").
  lifter: {enabled: true, hidden: 512, blocks: 2, dropout: 0.1, peak_window: 2, ray_grid: 65,
           mirror_average: true, history: 8, history_interval_s: 0.0666667}
train:
  stages: lifter
  init_checkpoint: ../../models/ego3dpose-lite.ckpt   # relative to this file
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
  keypoints_every: 1       # training frames whose stage-1 keypoints are cached (validation: all);
                           # the temporal lifter reads consecutive frames, so all of them
motion:
  seed: 2027               # the benchmark's synth seed: the same subjects and motion split
  first_sequence: 1000000  # the benchmark renders sequences 0..674
  pool_size: 200000
  threads: 1
  errors_from: train       # whose stage-1 errors the simulated samples copy
  limb_swap: 0.5           # share of sequences with limbs from another training sequence
  bone_noise_rad: 0.1      # bone-direction noise on top of the synth config's noise_rad
