# The held-out-motion benchmark's settings (config/synth/benchmark-heldout.yaml: its motion, its
# four splits, subjects, rig, mount jitter and augmentation) with MakeHuman bodies: every subject
# is its own CC0 MakeHuman person (../shared/data/body/makehuman, sim/makehuman.hpp): a body shape
# drawn over adult ranges at the subject's height (its thickness as MakeHuman's weight), a skin
# texture with tint jitter, an outfit and shoes with colour jitter, hair and eyebrows; skinned on
# our joints (sim/mesh_body.hpp) and drawn with its textures. The plan (motions, subjects, rooms)
# is the capsule file's: only the look differs.
#   build/bin/ego3dpose synth --config config/synth/makehuman-bodies.yaml --out DIR --frames N \
#       --seed S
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
body: makehuman
makehuman_pack: ../../../shared/data/body/makehuman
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
