# Hover scene (thesis Case 1): the vehicle holds 1 m above the board's reference point for
# 60 s in a light breeze with light turbulence.
# Paths are relative to this file; see scenes/landing.yaml for every key's unit and range.

vehicle: ../assets/vehicles/ux4001.yaml
camera: ../assets/cameras/quickcam_messenger.yaml
board: ../assets/boards/default.board

physics:
  rate: 1000.0               # [Hz]
  gravity: 9.81              # [m/s^2]

dock:
  size: [0.5, 0.5, 0.3]      # [m]
  centre: [0.09, 0.05]       # [m]

initial:
  position: [0.0, 0.0, 1.0]  # [m]
  yaw: 0.0                   # [rad]

wind:
  mean: [0.5, 0.0, 0.0]      # [m/s] light breeze from the south (toward +X_G)
  w20: 1.0                   # [m/s] light turbulence

duration: 70.0               # [s]

flight:                      # the flight code: estimator, fusion, controller, stack
  controller:
    hover:
      # Stiffer horizontal loop than the library default (controller/hover.cpp explains): it
      # relies on the fused estimate being IMU-propagated to the present (no latency left). The
      # disturbance is the autopilot's own attitude noise and its pitch drift (30 mrad by 60 s).
      xy: {kp: 0.32, ki: 0.30, kd: 0.36}   # [rad/m], [rad/(m s)], [rad s/m]
    landing:
      mode: hover              # thesis Case 1: hold above the reference point, never descend
      hover_height: 1.0        # [m] CM height Z_d

trial:
  hover_tolerance: 0.03      # [m] per axis, from hover_settle after acquisition on
  hover_settle: 5.0          # [s]
