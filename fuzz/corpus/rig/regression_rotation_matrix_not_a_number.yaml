left:
  camera: {model: kannala_brandt, width: 64, height: 64, fx: 20, fy: 20, cx: 32, cy: 32}
  T_device_from_cam: {rotation_matrix: [[x, 0, 0], [0, 1, 0], [0, 0, 1]]}
right:
  camera: {model: kannala_brandt, width: 64, height: 64, fx: 20, fy: 20, cx: 32, cy: 32}
