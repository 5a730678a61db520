# ego3dpose's default head-mounted rig: two fisheye cameras on an eyeglass frame, in front of the
# eyes, 10 cm apart, pitched 45° down so the wearer's body is in view (like UnrealEgo's glasses).
# This is our own calibration (an ideal equidistant lens); replace it with your rig's.
#
# Camera frames are OpenCV's (x right, y down, z along the optical axis). The device frame is the
# midpoint between the two cameras, x right, y down, z forward (where the wearer looks).
# Units: metres, pixels (the centre of the top-left pixel is (0, 0)), degrees.
#
# A camera is given inline (model: kannala_brandt | ocam) or as a file:
#   camera: {file: my_left.json, format: unrealego_json}   # or ocamcalib_txt, opencv_yaml
name: glasses-kb-1024

left:
  camera:
    model: kannala_brandt
    width: 1024
    height: 1024
    # Equidistant: r = f·θ, the 190° image circle (θ = 95°) touching the image edge at 512 px.
    fx: 308.8
    fy: 308.8
    cx: 511.5
    cy: 511.5
    skew: 0.0
    k: [0.0, 0.0, 0.0, 0.0]
    image_circle_radius: 512
    max_incidence_angle_deg: 95
  T_device_from_cam:
    translation: [-0.05, 0.0, 0.0]
    rotation_matrix:   # pitched 45° down: the optical axis is (0, sin 45°, cos 45°)
      - [1.0, 0.0, 0.0]
      - [0.0, 0.7071067811865476, 0.7071067811865476]
      - [0.0, -0.7071067811865476, 0.7071067811865476]

right:
  camera:
    model: kannala_brandt
    width: 1024
    height: 1024
    fx: 308.8
    fy: 308.8
    cx: 511.5
    cy: 511.5
    skew: 0.0
    k: [0.0, 0.0, 0.0, 0.0]
    image_circle_radius: 512
    max_incidence_angle_deg: 95
  T_device_from_cam:
    translation: [0.05, 0.0, 0.0]
    rotation_matrix:
      - [1.0, 0.0, 0.0]
      - [0.0, 0.7071067811865476, 0.7071067811865476]
      - [0.0, -0.7071067811865476, 0.7071067811865476]
