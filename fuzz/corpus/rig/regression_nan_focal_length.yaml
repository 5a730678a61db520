name: nan
left:
  camera: {model: kannala_brandt, width: 64, height: 64, fx: .nan, fy: 30, cx: 32, cy: 32}
right:
  camera: {model: kannala_brandt, width: 64, height: 64, fx: 30, fy: 30, cx: 32, cy: 32}
