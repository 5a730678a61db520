name: file-camera
left:
  camera: {file: calib.dat, format: unrealego_json}
  T_device_from_cam: {translation: [-0.05, 0, 0], rotation_wxyz: [1, 0, 0, 0]}
right:
  camera: {model: ocam, width: 64, height: 64, poly_world2cam: [30, 10, 1],
    poly_cam2world: [-30, 0, 0.01], center: [32, 32], affine: [1, 0, 0]}
  T_device_from_cam: {translation: [0.05, 0, 0]}

--8<--
{"name": "unreal_ego_pose", "size": [1024, 1024],
 "imageCircleRadius": 512, "image_center": [511.1, 510.9],
 "polynomialC2W": [-516.77, 0, 0.0018276, -9.4584e-06, 4.4604e-08, -9.4348e-11, 8.0998e-14],
 "polynomialW2C": [541.08, 134.0, -53.83, 60.96, -24.78, 12.45, -30.24, 26.9, 116.38],
 "affine": [0.99999, -3.6e-05, -4.9e-05]}