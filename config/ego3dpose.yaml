# ego3dpose configuration: tuning for the CLI and the daemon. Calibration lives in the rig file.
# Every key is optional; the value shown is the default. `ego3dpose config check` prints the
# effective values.

logging:
  # trace, debug, info, warn, error, critical or off. SPDLOG_LEVEL (e.g. "info,capture=debug")
  # overrides this at run time.
  level: info
  # Per-module levels: core, config, preproc, model, sim, data, capture, publish, pipeline.
  modules: {}

# The stereo rig's calibration (relative paths: to this file's folder, or its parent).
rig: config/rigs/glasses-kb-1024.yaml

# Preprocessing, shared by training and serving (EgoCap crop, resize, ImageNet normalisation).
preproc:
  output_size: 256        # pixels, square; the network's input size
  interpolation: area     # area (anti-aliased box filter) or linear (no anti-aliasing)
  mean: [0.485, 0.456, 0.406]   # RGB, ImageNet
  std: [0.229, 0.224, 0.225]
  flip_left: false        # mirror an eye horizontally (a camera mounted mirrored)
  flip_right: false
