# Default synthetic-data config (`ego3dpose synth` without --config). Relative paths are resolved
# against this file's folder. Motion folders that do not exist are skipped with a warning, so on a
# machine without ../shared the generator uses the assimp-testmodels takes and procedural motion.
rig: ../rigs/glasses-kb-1024.yaml
image_mode: direct256        # direct256 (render the preprocessed 256x256 view) | native
sensor: 1024x1024            # native size: 1024x1024 (UnrealEgo) | 1280x1024 (EgoCap)
baseline_m: 0                # > 0: override the rig's camera distance (metres)
fps: 30
frames_per_sequence: 40
frame_stride: 2              # motion frames between dataset frames
subjects: 40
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
# The head-mounted IMU each sequence writes to imu0/data.csv (docs/datasets.md "IMU"): a
# BMI088-class unit per subject, along the device's path through the mount.
imu:
  enabled: true
  rate_hz: 200
