image_width: 640
image_height: 480
camera_name: cam0
camera_matrix:
  rows: 3
  cols: 3
  data: [464.9, 0.0, 321.6, 0.0, 464.4, 238.2, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.112, 0.071, 0.0006, -0.0004, -0.011]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [464.9, 0.0, 321.6, 0.0, 0.0, 464.4, 238.2, 0.0, 0.0, 0.0, 1.0, 0.0]
