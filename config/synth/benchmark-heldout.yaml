# The held-out-motion benchmark (issue 34, docs/datasets.md "The unseen-motion benchmark"): the
# benchmark's settings (config/synth/benchmark.yaml) with more motion (the cgspeed playground
# takes) and a fourth split, unseen, of whole takes held out of everything training sees: stage
# 1's frames, the lifter's motion samples and limb swaps, and its error model all plan
# training-split sequences, and these takes are in no split but unseen. They are every take of
# three CMU actors (subjects 2, 3 and 6: walk, run, jump and balance, bend and scoop, swordplay,
# wash self, walk on uneven terrain, basketball dribbling in every direction) and another
# studio's boxing capture; worn by the test split's subjects, so unseen differs from test in its
# motion alone. Validation and test are take-disjoint from training, as before.
#   build/bin/ego3dpose synth --config config/synth/benchmark-heldout.yaml \
#       --out /work/datasets/heldout-27k --frames 27000 --seed 2027
# Capsule bodies; benchmark-heldout-mesh.yaml renders the same plan with mesh bodies, and
# benchmark-heldout-mixed.yaml (both looks) is what stage 1 streams. Results are quoted against
# these files: do not edit them.
rig: ../rigs/glasses-kb-1024.yaml
image_mode: direct256        # direct256 (render the preprocessed 256x256 view) | native
sensor: 1024x1024            # native size: 1024x1024 (UnrealEgo) | 1280x1024 (EgoCap)
baseline_m: 0                # > 0: override the rig's camera distance (metres)
fps: 30
frames_per_sequence: 40
frame_stride: 2              # motion frames between dataset frames
subjects: 80
# Not /usr/share/assimp/models/BVH as a folder: its 01_01 and 01_03 are CMU takes that cmu/ and
# cmu-cgspeed/ hold too (under other names, so they could land in two splits).
motion_paths:
  - ../../../shared/data/mocap/cmu
  - ../../../shared/data/mocap/cmu-cgspeed
  - ../../../shared/data/mocap/deepmimic
  - /usr/share/assimp/models/BVH/Boxing_Toes.bvh
unseen_takes: ["002_*", "003_*", "006_*", "Boxing_Toes"]
unseen_fraction: 0.12        # ~80 of 675 sequences, ~3,200 frames
mocap_fraction: 0.7          # share of sequences from files (the rest procedural)
procedural: true
mirror: true
speed_min: 0.8
speed_max: 1.25
noise_rad: 0.02
threads: 2
body: capsules
mount:
  device_in_head: [0.13, 0.0, 0.07]   # metres (for 1.75 m), head frame x forward, z up
  extra_pitch_deg: 0.0
  jitter_translation_m: 0.008
  jitter_rotation_deg: 3.0
subject:
  min_height_m: 1.5
  max_height_m: 2.0
  proportion_jitter: 0.05
  min_thickness: 0.8
  max_thickness: 1.25
augment: true
augment_options:
  noise_std_max: 6.0
  blur_probability: 0.3
  blur_sigma_max: 1.2
  exposure_range: 0.35
  color_shift: 0.08
  jpeg_probability: 0.4
