image_width: 640
image_height: 480
camera_name: cam3
camera_matrix:
  rows: 3
  cols: 3
  data: [463.1, 0.0, 322.4, 0.0, 463.6, 240.6, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.105, 0.069, -0.0005, -0.0003, -0.01]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [463.1, 0.0, 322.4, 0.0, 0.0, 463.6, 240.6, 0.0, 0.0, 0.0, 1.0, 0.0]
