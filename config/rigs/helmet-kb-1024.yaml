# A second head-mounted rig, unlike the default in every way the shipped model could depend on:
# 180° lenses with barrel distortion beyond the equidistant (k1 = 0.03) instead of ideal 190° ones,
# 13 cm apart instead of 10, pitched 35° down instead of 45. Used to measure the shipped model on
# a rig it was not trained for, and per-rig fine-tuning (docs/own-headset.md, docs/results.md).
# Frames and units as config/rigs/glasses-kb-1024.yaml.
name: helmet-kb-1024

left:
  camera:
    model: kannala_brandt
    width: 1024
    height: 1024
    # The 180° image circle (θ = 90°) touches the image edge at 512 px: f·θ·(1 + k1·θ²) = 512.
    fx: 303.4848
    fy: 303.4848
    cx: 511.5
    cy: 511.5
    skew: 0.0
    k: [0.03, 0.0, 0.0, 0.0]
    image_circle_radius: 512
    max_incidence_angle_deg: 90
  T_device_from_cam:
    translation: [-0.065, 0.0, 0.0]
    rotation_matrix:   # pitched 35° down: the optical axis is (0, sin 35°, cos 35°)
      - [1.0, 0.0, 0.0]
      - [0.0, 0.8191520442889918, 0.573576436351046]
      - [0.0, -0.573576436351046, 0.8191520442889918]

right:
  camera:
    model: kannala_brandt
    width: 1024
    height: 1024
    fx: 303.4848
    fy: 303.4848
    cx: 511.5
    cy: 511.5
    skew: 0.0
    k: [0.03, 0.0, 0.0, 0.0]
    image_circle_radius: 512
    max_incidence_angle_deg: 90
  T_device_from_cam:
    translation: [0.065, 0.0, 0.0]
    rotation_matrix:
      - [1.0, 0.0, 0.0]
      - [0.0, 0.8191520442889918, 0.573576436351046]
      - [0.0, -0.573576436351046, 0.8191520442889918]
