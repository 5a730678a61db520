#!publish.tcp.port=7001;logging.level=debug;pipeline.threaded=false
# ego3dpose configuration: tuning for the daemon (ego3dposed) and the CLI (ego3dpose).
# Calibration lives in the rig file. Every key is optional except model.checkpoint; the value
# shown is the default unless a comment says otherwise. `ego3dpose config check` validates this
# file and prints the effective values; ego3dposed logs them at start-up.
# Relative paths are resolved against this file's folder, or its parent ("config/..." works from
# the repository root).

logging:
  # trace, debug, info, warn, error, critical or off. SPDLOG_LEVEL (e.g. "info,capture=debug")
  # overrides this at run time. Reloaded on SIGHUP.
  level: info
  # Per-module levels: core, config, preproc, model, sim, data, capture, publish, pipeline, daemon.
  modules: {}

# The stereo rig's calibration (config/rigs/*.yaml). Replays of EuRoC sequences and the synthetic
# source bring their own cameras and ignore it.
rig: config/rigs/glasses-kb-1024.yaml

# Preprocessing, shared by training and serving (EgoCap crop, resize, ImageNet normalisation).
preproc:
  output_size: 256        # pixels, square; must equal the model's input size
  interpolation: area     # area (anti-aliased box filter) or linear (no anti-aliasing)
  mean: [0.485, 0.456, 0.406]   # RGB, ImageNet; must match the model's normalisation
  std: [0.229, 0.224, 0.225]
  flip_left: false        # mirror an eye horizontally (a camera mounted mirrored)
  flip_right: false

capture:
  # v4l2_pair (two cameras), v4l2_sbs (one side-by-side ste