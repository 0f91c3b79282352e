image_width: 640
image_height: 480
camera_matrix:
  rows: 3
  cols: 3
  data: [772.5, 0, 319.5, 0, 772.5, 239.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 4
  data: [0, 0, 0, 0]
