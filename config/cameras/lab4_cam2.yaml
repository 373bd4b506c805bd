image_width: 640
image_height: 480
camera_name: cam2
camera_matrix:
  rows: 3
  cols: 3
  data: [467.3, 0.0, 319.2, 0.0, 466.9, 236.8, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.121, 0.083, 0.0004, 0.0002, -0.015]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [467.3, 0.0, 319.2, 0.0, 0.0, 466.9, 236.8, 0.0, 0.0, 0.0, 1.0, 0.0]
