# Monte Carlo sweep of faults beyond the camera (sim/trial_params.h FaultParams): sweep_nominal's
# starts and conditions, and per trial one fault drawn by `faults.select` (1 gyro_bias_step,
# 2 accel_spike, 3 imu_stop, 4 attitude_jump, 5 rotor_loss, 6 camera_frozen, 7 frame_time_jump,
# 8 link_loss) with its time and size drawn too. Every fault has its safe outcome (README,
# "Faults"); scripts/fault-table counts the outcomes per fault.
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
  position: [0.0, 0.0, 1.5]  # [m] nominal; randomised below
  yaw: 0.0                   # [rad]

wind:
  mean: [0.0, 0.0, 0.0]      # [m/s] randomised below
  w20: 0.5                   # [m/s] light turbulence

camera_sim: {}               # defaults: 15 fps, 30 ms latency, read + shot noise, image-space motion blur

duration: 90.0               # [s]

faults:
  select: 1
  gyro_bias_step: {at: 4.0, rate_B: [0.0, 0.0, 0.0]}              # [s], [rad/s]
  accel_spike: {at: 4.0, duration: 0.1, accel_B: [0.0, 0.0, 0.0]}  # [s], [s], [m/s^2]
  imu_stop: {at: 4.0, duration: 1.0}                               # [s]
  attitude_jump: {at: 4.0, roll: 0.0, pitch: 0.0, yaw: 0.0}        # [s], [rad]
  rotor_loss: {at: 4.0, rotor: 0, fraction: 0.0}                   # [s], [-], [-]
  camera_frozen: {at: 4.0, duration: 1.0}                          # [s]
  frame_time_jump: {at: 4.0, offset: 0.0}                          # [s]
  link_loss: {at: 4.0, duration: 1.0}                              # [s]

randomize:
  initial.position[0]: {uniform: [-0.5, 0.5]}     # [m]
  initial.position[1]: {uniform: [-0.5, 0.5]}     # [m]
  initial.position[2]: {uniform: [1.0, 2.5]}      # [m]
  initial.yaw: {uniform: [-3.14159, 3.14159]}     # [rad] any heading
  wind.mean[0]: {uniform: [-0.5, 0.5]}            # [m/s] light wind
  wind.mean[1]: {uniform: [-0.5, 0.5]}            # [m/s]
  camera_sim.gain: {uniform: [0.8, 1.2]}          # [-] exposure error
  faults.select: {integer: [1, 8]}
  faults.gyro_bias_step.at: {uniform: [2.0, 8.0]}
  faults.gyro_bias_step.rate_B[0]: {uniform: [-0.02, 0.02]}
  faults.gyro_bias_step.rate_B[1]: {uniform: [-0.02, 0.02]}
  faults.gyro_bias_step.rate_B[2]: {uniform: [-0.03, 0.03]}
  faults.accel_spike.at: {uniform: [2.0, 8.0]}
  faults.accel_spike.duration: {uniform: [0.02, 0.2]}
  faults.accel_spike.accel_B[0]: {uniform: [-10.0, 10.0]}
  faults.accel_spike.accel_B[2]: {uniform: [-30.0, 30.0]}
  faults.imu_stop.at: {uniform: [2.0, 8.0]}
  faults.imu_stop.duration: {loguniform: [0.05, 10.0]}
  faults.attitude_jump.at: {uniform: [2.0, 8.0]}
  faults.attitude_jump.roll: {uniform: [-0.05, 0.05]}
  faults.attitude_jump.pitch: {uniform: [-0.05, 0.05]}
  faults.attitude_jump.yaw: {uniform: [-0.5, 0.5]}
  faults.rotor_loss.at: {uniform: [2.0, 8.0]}
  faults.rotor_loss.rotor: {integer: [0, 3]}
  faults.rotor_loss.fraction: {uniform: [0.0, 0.3]}
  faults.camera_frozen.at: {uniform: [2.0, 8.0]}
  faults.camera_frozen.duration: {loguniform: [0.1, 5.0]}
  faults.frame_time_jump.at: {uniform: [2.0, 8.0]}
  faults.frame_time_jump.offset: {uniform: [-1.0, 1.0]}
  faults.link_loss.at: {uniform: [2.0, 8.0]}
  faults.link_loss.duration: {loguniform: [0.05, 10.0]}

flight:                      # the flight code: estimator, fusion, controller, stack
  # Stiffer horizontal loop than the library default (controller/hover.cpp explains): it relies
  # on the fused estimate being IMU-propagated to the present (no latency left).
  controller:
    hover:
      xy: {kp: 0.32, ki: 0.30, kd: 0.36}   # [rad/m], [rad/(m s)], [rad s/m]
