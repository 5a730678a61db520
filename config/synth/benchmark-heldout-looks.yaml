# The held-out benchmark's plan (config/synth/benchmark-heldout.yaml) in the looks stage 1 learns
# after its capsule start: every body look (MakeHuman people in clothes, the glTF meshes and
# capsules), photographs on floors and walls, and the camera effects. Stage 1 streams its training split
# (config/train/heldout/stage1-looks.yaml); rendered, it is the benchmark's "looks" variant:
#   build/bin/ego3dpose synth --config config/synth/benchmark-heldout-looks.yaml \
#       --out /work/datasets/heldout-looks-8k --frames 8000 --seed 2027
# Needs the photographs scripts/setup.sh unpacks (data/photos/ufoai). Do not edit: results are
# quoted against it.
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
body: mixed                  # per sequence: MakeHuman people 45 %, glTF meshes 25 %, capsules 30 %
mesh_fraction: 0.25
makehuman_fraction: 0.45
makehuman_pack: ../../../shared/data/body/makehuman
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
# Real-looking places (docs/datasets.md "Photographs"): photographs from Debian packages on the
# floors and walls of most rooms and outdoor scenes (the rest keep the procedural checkers).
photos:
  fraction: 0.75
  texture_size: 256
  floors:                        # indoor: carpets, wood, parquet, tiles, linoleum, marble, concrete
    - ../../data/photos/ufoai/textures/tex_buildings/carpet*
    - ../../data/photos/ufoai/textures/tex_mattn/carpet*
    - ../../data/photos/ufoai/textures/tex_furniture/jap_carpet*
    - ../../data/photos/ufoai/textures/tex_buildings/floor*
    - ../../data/photos/ufoai/textures/tex_misc/laminate*
    - ../../data/photos/ufoai/textures/tex_material/wood0*
    - ../../data/photos/ufoai/textures/tex_material/s_wood*
    - ../../data/photos/ufoai/textures/tex_buildings/tile*
    - ../../data/photos/ufoai/textures/tex_mattn/floor0*
    - ../../data/photos/ufoai/textures/tex_mattn/marmor*
    - ../../data/photos/ufoai/textures/tex_base/lab_floor*
    - ../../data/photos/ufoai/textures/tex_nature/tile_teracota*
    - ../../data/photos/ufoai/textures/tex_buildings/concrete*
  grounds:                       # outdoor: asphalt, paving, concrete, grass, dirt, gravel, sand
    - ../../data/photos/ufoai/textures/tex_streets/street0*
    - ../../data/photos/ufoai/textures/tex_streets/pavement*
    - ../../data/photos/ufoai/textures/tex_mattn/street0*
    - ../../data/photos/ufoai/textures/tex_buildings/paving*
    - ../../data/photos/ufoai/textures/tex_buildings/sidewalk*
    - ../../data/photos/ufoai/textures/tex_buildings/streetbricks*
    - ../../data/photos/ufoai/textures/tex_material/conc0*
    - ../../data/photos/ufoai/textures/tex_mattn/concrete*
    - ../../data/photos/ufoai/textures/tex_nature/grass*
    - ../../data/photos/ufoai/textures/tex_mattn/grass*
    - ../../data/photos/ufoai/textures/tex_terrain/grass.jpg
    - ../../data/photos/ufoai/textures/tex_nature/dirt*
    - ../../data/photos/ufoai/textures/tex_nature/soil*
    - ../../data/photos/ufoai/textures/tex_nature/drymud*
    - ../../data/photos/ufoai/textures/tex_nature/rockyground*
    - ../../data/photos/ufoai/textures/tex_nature/wood_chips*
    - ../../data/photos/ufoai/textures/tex_mattn/dirt*
    - ../../data/photos/ufoai/textures/tex_dirt
    - ../../data/photos/ufoai/textures/tex_nature/sand*
    - ../../data/photos/ufoai/textures/tex_nature/desert*
    - ../../data/photos/ufoai/textures/tex_mattn/sand*
  walls:                         # facades, brick, plaster, interior walls, wallpaper, panels
    - ../../data/photos/ufoai/textures/tex_mattn/wall*
    - ../../data/photos/ufoai/textures/tex_mattn/brick*
    - ../../data/photos/ufoai/textures/tex_buildings/wall*
    - ../../data/photos/ufoai/textures/tex_buildings/cementwall*
    - ../../data/photos/ufoai/textures/tex_buildings/japwall*
    - ../../data/photos/ufoai/textures/tex_base/lab_wall*
# What real fisheye modules do (sim/camera_effects.hpp): motion blur from head rotation, sensor
# noise that grows with the signal, auto-exposure drift.
camera_effects:
  enabled: true
augment: true
augment_options:
  noise_std_max: 6.0
  blur_probability: 0.3
  blur_sigma_max: 1.2
  exposure_range: 0.35
  color_shift: 0.08
  jpeg_probability: 0.4
