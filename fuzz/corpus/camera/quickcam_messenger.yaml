# Logitech QuickCam Messenger, the thesis' webcam (SPEC §3.2): 640x480, ~45 deg horizontal
# angle of view (2 atan(320 / 772.5) = 45.0 deg), mild barrel distortion (k1 < 0).
# Format: the YAML written by ROS camera_calibration / OpenCV, so a real calibration drops in.
# camera_matrix [px]: fx, skew, cx / 0, fy, cy / 0, 0, 1 (OpenCV pixel centres: (0,0) is the
# centre of the top-left pixel). distortion_coefficients: k1, k2, p1, p2, k3 (Eq. 2.32).
image_width: 640
image_height: 480
camera_name: quickcam_messenger
camera_matrix:
  rows: 3
  cols: 3
  data: [772.5, 0, 319.5, 0, 772.5, 239.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.06, 0.03, 0.0004, -0.0003, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [772.5, 0, 319.5, 0, 0, 772.5, 239.5, 0, 0, 0, 1, 0]
