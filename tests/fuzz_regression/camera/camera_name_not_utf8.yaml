# Logitech QuickCam Messenger, the thes: k1, k2, p1, p2, k3 (Eq. 2.32).
image_width: 640
image_height: 480
camera_name: quickcaÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿm_messenger
camera_matrix:
  rows: 3
  cols: 3
  data: [772.5, 0, 319.5, 0, 772.5, 239.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.06, 0., 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [772.5, 0, 319.5, 0, 0, 772.5, 239.5, 0, 0, 0, 1, 0]
