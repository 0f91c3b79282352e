# Base scene of the failsafe tests (tests/sim/failsafe_test.cpp; issue 5, must-show d): the
# default landing (scenes/landing.yaml: 1 m above the reference point, no wind, default camera
# simulation) with a shorter time limit. The test appends the `faults:` section (board hidden,
# camera dead, board absent) and the `controller:` failsafe settings of each case, and writes the
# variant to a temporary directory with the asset paths below made absolute.
# Paths are relative to this file; see scenes/landing.yaml for every key's unit and range.

vehicle: ../../../assets/vehicles/ux4001.yaml
camera: ../../../assets/cameras/quickcam_messenger.yaml
board: ../../../assets/boards/default.board

physics:
  rate: 1000.0               # [Hz]
  gravity: 9.81              # [m/s^2]

dock:
  size: [0.5, 0.5, 0.3]      # [m]
  centre: [0.09, 0.05]       # [m]

initial:
  position: [0.0, 0.0, 1.0]  # [m] CM in G
  yaw: 0.0                   # [rad]

camera_sim: {}               # defaults: 15 fps, 30 ms latency, read + shot noise, motion blur

duration: 40.0               # [s] time limit of every case (each ends well before it)
