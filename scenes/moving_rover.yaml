# A landing on a moving rover (issue 14): the dock drives at 1 m/s on a circle of 10 m radius
# (turn rate 0.1 rad/s), the vehicle starts 1 m above the board flying along with it
# (initial.velocity is relative to the deck). Otherwise scenes/landing.yaml.
# Paths are relative to this file. Units SI; frames SPEC §2 (G: origin at the board's reference
# point on its top surface, X north, Y west, Z up).

vehicle: ../assets/vehicles/ux4001.yaml     # vehicle asset
camera: ../assets/cameras/quickcam_messenger.yaml  # camera calibration (ROS/OpenCV YAML)
board: ../assets/boards/default.board       # marker board (thesis Table 3.2 format)

physics:
  rate: 1000.0               # [Hz] fixed physics step, [1, 1e5]
  gravity: 9.81              # [m/s^2] along -Z_G, [0, 100]

dock:                        # box carrying the board; its top face is z = 0 of the deck frame D
  size: [0.5, 0.5, 0.3]      # [m] extent in X, Y and height (ground plane at z = -height), each [0.01, 100]
  centre: [0.09, 0.05]       # [m] centre of the top face in D
  friction: 0.9              # [-] Coulomb friction of dock and ground, [0, 2]
  motion:                    # sim/dock.h; D = G at t = 0
    circle: {speed: 1.0, heading: 0.0, turn_rate: 0.1}   # [m/s], [rad], [rad/s]

initial:
  position: [0.0, 0.0, 1.0]  # [m] CM in G, each [-1000, 1000]
  velocity: [0.0, 0.0, 0.0]  # [m/s] relative to the deck, each [-100, 100]
  yaw: 0.0                   # [rad] [-pi, pi]

wind:
  mean: [0.0, 0.0, 0.0]      # [m/s] constant wind in G, each [-50, 50]
  w20: 0.0                   # [m/s] wind speed at 20 ft setting Dryden turbulence (MIL-F-8785C), [0, 50]; 0: none
  min_advection_speed: 1.0   # [m/s] floor of the speed carrying the turbulence past the vehicle, (0, 50]

duration: 60.0               # [s] trial length, (0, 36000]

flight:                      # the flight code: estimator, fusion, controller, stack
  # Stiffer horizontal loop than the library default (controller/hover.cpp explains): it relies
  # on the fused estimate being IMU-propagated to the present (no latency left).
  controller:
    hover:
      xy: {kp: 0.32, ki: 0.30, kd: 0.36}   # [rad/m], [rad/(m s)], [rad s/m]
  # The board's own motion from the autopilot's GNSS-aided velocity (estimator/board_motion.h): its
  # acceleration fed forward, the cut timed on the heave (README "Moving dock").
  board_motion: {enabled: true}
