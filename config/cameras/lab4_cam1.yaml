image_width: 640
image_height: 480
camera_name: cam1
camera_matrix:
  rows: 3
  cols: 3
  data: [461.8, 0.0, 317.9, 0.0, 462.4, 241.3, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.098, 0.064, -0.0003, 0.0005, -0.008]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [461.8, 0.0, 317.9, 0.0, 0.0, 462.4, 241.3, 0.0, 0.0, 0.0, 1.0, 0.0]
