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
  # v4l2_pair (two cameras), v4l2_sbs (one side-by-side stereo camera), replay_folder (a folder
  # of stereo image pairs), replay_euroc (a EuRoC/TUM-VI sequence), synthetic (rendered live).
  # Default: v4l2_sbs. This bundled config replays the held-out demo sequence instead.
  source: replay_euroc
  # v4l2_pair: [left, right]; v4l2_sbs: [device]. Prefer stable /dev/v4l/by-id/... paths.
  devices: [/dev/video0]
  pixel_format: mjpeg     # mjpeg or yuyv
  width: 2560             # of one device's frame (side-by-side: both eyes)
  height: 960
  fps: 30
  buffer_count: 4         # driver (MMAP) buffers per device
  swap_lr: false          # v4l2_sbs: the left half of the frame is the right eye
  pair_tolerance: 0.5     # v4l2_pair: largest |Δt| of a pair, in frame periods
  frames_in_flight: 2     # pairs the pipeline may hold at once (sizes the frame pool)
  no_signal_after_ms: 1000  # no pair for this long reports "no signal" to clients
  retry_initial_ms: 100   # back-off of reopening a vanished camera ...
  retry_max_ms: 1000      # ... doubling up to this (serving resumes within ~1 s of a replug)
  timestamp_resync_frames: 30  # consecutive bad timestamps accepted as a new timeline
  replay:
    path: demo/sequence   # replay_folder / replay_euroc: the recording (scripts/setup.sh renders it)
    rate: 30              # frames per second; 0 = as fast as possible
    loop: true            # start again at the end (false: the daemon exits at the end)

# The live synthetic source (capture.source: synthetic).
synthetic:
  synth_config: ""        # a synth config (config/synth/*.yaml); "" = built-in defaults
  seed: 1
  rate_hz: 15             # 0 = as fast as the renderer goes

model:
  checkpoint: models/ego3dpose-lite.ckpt   # required
  threads: 2              # libtorch intra-op threads
  warmup_runs: 2          # forward passes at load; READY=1 is sent after them
  device: cpu             # cpu, or cuda / cuda:N with a CUDA build of libtorch
  channels_last: true     # NHWC memory layout (faster on CPU, same results)
  fold_batchnorm: true    # BatchNorm folded into the layer before it (faster, same results)
  # mirror_average: false # the checkpoint's setting unless given: false halves stage 1's cost
                          # for a model trained with it, at some accuracy (docs/model.md)

# Pose streaming (docs/protocol.md).
publish:
  bind_address: 127.0.0.1   # loopback only; 0.0.0.0 to serve the network
  tcp_enabled: true         # binary protocol
  tcp_port: 7450
  json_enabled: true        # JSON lines (watch with: nc 127.0.0.1 7451)
  json_port: 7451
  websocket_enabled: true   # JSON text frames, for browsers
  websocket_port: 7452
  max_clients: 16           # over all servers; more are refused with a message
  max_clients_per_address: 8  # one remote host's share (0 = no limit; 127.0.0.1 and ::1 exempt)
  reserved_clients_per_port: 4  # slots each enabled port keeps, so no port starves another
  queue_depth: 8            # poses queued per client before the oldest is dropped
  drain_timeout_ms: 500     # on stop: time clients get to receive what is queued
  write_timeout_ms: 2000    # a client that takes no byte for this long is cut off (0 = never)
  handshake_timeout_ms: 3000  # a request on the WebSocket port (upgrade or viewer file) is complete
  max_pending_requests: 64  # requests not yet complete, over all hosts (oldest cut off beyond)
  max_pending_requests_per_address: 16  # one host's share of them
  send_buffer_bytes: 32768  # per-client socket buffer (small: stale poses wait in our queue)
  viewer_enabled: true      # the viewer page at http://127.0.0.1:7452/ (docs/clients.md)
  viewer_root: ""           # its files; "" = <bin>/../share/ego3dpose/viewer beside the daemon
  preview_rate_hz: 10       # input images + 2D joints sent to viewers per second (0 = none)
  # Web pages (by Origin, "http://host:port") that may open the WebSocket stream besides the
  # viewer page this port serves; "*" = any page. Clients without an Origin are not affected.
  allowed_origins: []

smoothing:                # One Euro filter per joint, timed by capture timestamps (docs/clients.md)
  enabled: true
  min_cutoff_hz: 1.5      # cutoff at rest: lower = less jitter, more lag on slow moves
  beta: 0.5               # cutoff rise per m/s of joint speed: higher = less lag on fast moves
  d_cutoff_hz: 1.0        # smoothing of the speed estimate
  reset_after_s: 0.5      # a longer gap (no signal) restarts the filter

wearer:                   # who wears the headset (issue 35; docs/model.md "Gravity and height")
  imu: auto               # auto: a recording's mav0/imu0, or with cameras the first Linux IIO IMU;
                          # none; or an IIO device (iio:device2) or driver name (bmi160): docs/capture.md
  imu_rate_hz: 200        # asked of an IIO IMU's driver
  imu_rotation: [1, 0, 0, 0, 1, 0, 0, 0, 1]   # the IMU's axes in the rig's device frame, row by row
  height_m: 0             # standing height in metres for a model that reads it; 0 = not given

vmc:                      # VMC protocol (OSC over UDP) for VSeeFace, Warudo, VNyan (docs/clients.md)
  enabled: true
  host: 127.0.0.1         # the receiver (VMC "Performer" mode: we send, the avatar app listens)
  port: 39539             # the VMC default port
  bundle: true            # OSC bundles (each under 1400 bytes); false: one datagram per message
  root_yaw_flip: false    # turn the avatar 180 degrees (a mirrored view)

pipeline:
  frame_timeout_ms: 100     # how long a stage waits before checking for stop and status
  status_period_ms: 1000    # status to clients, STATUS= to systemd, a log line
  latency_window: 1024      # samples behind the p50/p99 latency figures
  pose_pool: 8              # PoseFrames in circulation
  # Frames in a row whose processing may throw (network, preprocessing, a publisher) before the
  # daemon gives up: state "failed", exit code 1, and systemd restarts it. One bad frame is
  # skipped and counted (status drops.errors).
  max_consecutive_errors: 30
