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

# The error budget (README "Error budget": each magnitude and where it comes from): the true
# world differs from what the flight code is told. scenes/landing.yaml stays exact.
errors:
  marker_placement: 0.0002   # [m] sigma per marker and axis, drawn from the trial's seed

flight:                      # the flight code: estimator, fusion, controller, stack
  # The prior-bias estimate learns only from fits over at least three markers: a sheet that is not
  # flat tilts the two small markers, all that is seen below ~0.6 m, by up to ~20 mrad, which the
  # two-marker default takes for an attitude bias (README "Error budget").
  estimator:
    prior_bias: {min_markers: 3}
  # Stiffer horizontal loop than the library default (controller/hover.cpp explains): it relies
  # on the fused estimate being IMU-propagated to the present (no latency left).
  controller:
    hover:
      xy: {kp: 0.32, ki: 0.30, kd: 0.36}   # [rad/m], [rad/(m s)], [rad s/m]

randomize:
  initial.position[0]: {uniform: [-0.5, 0.5]}     # [m]
  initial.position[1]: {uniform: [-0.5, 0.5]}     # [m]
  initial.position[2]: {uniform: [1.0, 2.5]}      # [m]
  initial.yaw: {uniform: [-3.14159, 3.14159]}     # [rad] any heading
  wind.mean[0]: {uniform: [-0.5, 0.5]}            # [m/s] light wind
  wind.mean[1]: {uniform: [-0.5, 0.5]}            # [m/s]
  camera_sim.gain: {uniform: [0.8, 1.2]}          # [-] exposure error
  # Error budget (README "Error budget"); scripts/sensitivity turns these on one at a time.
  trial.calib_focal_error: {normal: [0.0, 0.01], clip: [-0.03, 0.03]}  # [-] 1 % sigma
  trial.calib_cx_error: {normal: [0.0, 2.0], clip: [-6, 6]}            # [px]
  trial.calib_cy_error: {normal: [0.0, 2.0], clip: [-6, 6]}            # [px]
  trial.calib_k1_error: {normal: [0.0, 0.01], clip: [-0.03, 0.03]}     # [-]
  errors.print_scale: {normal: [0.0, 0.005], clip: [-0.015, 0.015]}    # [-]
  errors.bow_x: {normal: [0.0, 0.002], clip: [-0.006, 0.006]}          # [m]
  errors.bow_y: {normal: [0.0, 0.001], clip: [-0.003, 0.003]}          # [m]
  errors.mount_roll: {normal: [0.0, 0.0087], clip: [-0.026, 0.026]}    # [rad] 0.5 deg sigma
  errors.mount_pitch: {normal: [0.0, 0.0087], clip: [-0.026, 0.026]}   # [rad]
  errors.mount_yaw: {normal: [0.0, 0.0175], clip: [-0.052, 0.052]}     # [rad] 1 deg sigma
  errors.imu_roll: {normal: [0.0, 0.0035], clip: [-0.0105, 0.0105]}    # [rad] 0.2 deg sigma
  errors.imu_pitch: {normal: [0.0, 0.0035], clip: [-0.0105, 0.0105]}   # [rad]
  errors.imu_yaw: {normal: [0.0, 0.0087], clip: [-0.026, 0.026]}       # [rad] 0.5 deg sigma
  errors.time_offset: {normal: [0.0, 0.005], clip: [-0.015, 0.015]}    # [s]

trial:
  landing_control: autopilot_precland

precland: {}                 # PX4's defaults (PLD_HACC_RAD 0.2 m, PLD_BTOUT 5 s, ...)
