# sweep_nominal.yaml with the autopilot's own precision landing (sim/precland.h) in place of the
# thesis' controller: the flight stack and its bridge send LANDING_TARGET (local NED), as
# `quadland-onboard --output landing-target` does, and the simulated autopilot flies PX4's precland
# states with PX4's default parameters. Everything else - conditions, randomisation, seeds - is
# sweep_nominal's, so the two sweeps compare the controllers on the same trials.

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
  position: [0.0, 0.0, 1.5]  # [m] nominal; randomised below
  yaw: 0.0                   # [rad]

wind:
  mean: [0.0, 0.0, 0.0]      # [m/s] randomised below
  w20: 0.5                   # [m/s] light turbulence

camera_sim: {}               # defaults: 15 fps, 30 ms latency, read + shot noise, image-space motion blur

duration: 90.0               # [s]

randomize:
  initial.position[0]: {uniform: [-0.5, 0.5]}     # [m]
  initial.position[1]: {uniform: [-0.5, 0.5]}     # [m]
  initial.position[2]: {uniform: [1.0, 2.5]}      # [m]
  initial.yaw: {uniform: [-3.14159, 3.14159]}     # [rad] any heading
  wind.mean[0]: {uniform: [-0.5, 0.5]}            # [m/s] light wind
  wind.mean[1]: {uniform: [-0.5, 0.5]}            # [m/s]
  camera_sim.gain: {uniform: [0.8, 1.2]}          # [-] exposure error

# Stiffer horizontal loop than the library default (controller/hover.cpp explains): it relies
# on the fused estimate being IMU-propagated to the present (no latency left).
controller:
  hover:
    xy: {kp: 0.32, ki: 0.30, kd: 0.36}   # [rad/m], [rad/(m s)], [rad s/m]

trial:
  landing_control: autopilot_precland

precland: {}                 # PX4's defaults (PLD_HACC_RAD 0.2 m, PLD_BTOUT 5 s, ...)
