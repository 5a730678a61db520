# The benchmark's settings (config/synth/benchmark.yaml) with both looks: each sequence is drawn
# with human-looking mesh bodies (config/synth/mesh-bodies.yaml) with probability mesh_fraction,
# else with capsules; the motions, subjects and rooms are the benchmark's, sequence for sequence.
# The model shipped until 2026-12-25 (`git show 6666660:scripts/train_shipped_model.sh`): its stage 1 is continued on a stream of it (scripts/train_shipped_model.sh):
#   build/bin/ego3dpose synth --config config/synth/mixed-bodies.yaml --out DIR --frames N --seed S
rig: ../rigs/glasses-kb-1024.yaml
image_mode: direct256        # direct256 (render the preprocessed 256x256 view) | native
sensor: 1024x1024            # native size: 1024x1024 (UnrealEgo) | 1280x1024 (EgoCap)
baseline_m: 0                # > 0: override the rig's camera distance (metres)
fps: 30
frames_per_sequence: 40
frame_stride: 2              # motion frames between dataset frames
subjects: 80           
motion_paths:
  - ../../../shared/data/mocap/cmu
  - ../../../shared/data/mocap/deepmimic
  - /usr/share/assimp/models/BVH
mocap_fraction: 0.7          # share of sequences from files (the rest procedural)
procedural: true
mirror: true
speed_min: 0.8
speed_max: 1.25
noise_rad: 0.02
threads: 2
body: mixed
mesh_fraction: 0.5
body_meshes:
  - ../../../shared/data/body/human-male.glb
  - ../../../shared/data/body/human-female.glb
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
