# Monte Carlo sweep on a ship's deck (issue 14): heave up to 0.3 m with 6-12 s periods, roll and
# pitch up to 5 deg (6-12 s), a drift of 0-1 m/s in any heading (sim/dock.h `ship`), under
# sweep_windy's conditions (Dryden gusts, light, dropped frames, latency, the error budget). The
# dock is 1.2 m tall, so the ground (the sea) stays below its lowest heave. The vehicle starts
# flying along with the deck (initial.velocity is relative to it), placed as in sweep_windy.
# Paths are relative to this file; see scenes/landing.yaml for every key's unit and range.

vehicle: ../assets/vehicles/ux4001.yaml
camera: ../assets/cameras/quickcam_messenger.yaml
board: ../assets/boards/default.board

physics:
  rate: 1000.0               # [Hz]
  gravity: 9.81              # [m/s^2]

dock:
  size: [0.5, 0.5, 1.2]      # [m]
  centre: [0.09, 0.05]       # [m]
  motion:
    ship:                    # every number randomised below
      speed: 0.5             # [m/s] drift
      heading: 0.0           # [rad]
      heave: {amplitude: [0.3, 0.0, 0.0], period: [8.0, 10.0, 10.0], phase: [0.0, 0.0, 0.0]}
      roll: {amplitude: [0.087, 0.0, 0.0], period: [8.0, 10.0, 10.0], phase: [0.0, 0.0, 0.0]}
      pitch: {amplitude: [0.087, 0.0, 0.0], period: [8.0, 10.0, 10.0], phase: [0.0, 0.0, 0.0]}

initial:
  position: [0.0, 0.0, 1.5]  # [m] nominal; randomised below
  yaw: 0.0                   # [rad]

wind:
  mean: [0.0, 0.0, 0.0]      # [m/s] randomised below
  w20: 3.0                   # [m/s] moderate Dryden turbulence (randomised below)

camera_sim:
  drop_probability: 0.1      # [-] 10 % of frames lost
  latency: 0.075             # [s] randomised below
  lighting:
    ambient: 0.45            # [-] randomised below (30-100 % of nominal)
    sun: 0.55                # [-]

duration: 120.0              # [s]

# The error budget (README "Error budget": each magnitude and where it comes from): the true
# world differs from what the flight code is told. scenes/landing.yaml stays exact.
errors:
  marker_placement: 0.0002   # [m] sigma per marker and axis, drawn from the trial's seed

randomize:
  dock.motion.ship.speed: {uniform: [0.0, 1.0]}                  # [m/s]
  dock.motion.ship.heading: {uniform: [-3.14159, 3.14159]}       # [rad]
  dock.motion.ship.heave.amplitude[0]: {uniform: [0.0, 0.3]}     # [m]
  dock.motion.ship.heave.period[0]: {uniform: [6.0, 12.0]}       # [s]
  dock.motion.ship.heave.phase[0]: {uniform: [-3.14159, 3.14159]}  # [rad]
  dock.motion.ship.roll.amplitude[0]: {uniform: [0.0, 0.0873]}   # [rad] 5 deg
  dock.motion.ship.roll.period[0]: {uniform: [6.0, 12.0]}        # [s]
  dock.motion.ship.roll.phase[0]: {uniform: [-3.14159, 3.14159]}   # [rad]
  dock.motion.ship.pitch.amplitude[0]: {uniform: [0.0, 0.0873]}  # [rad]
  dock.motion.ship.pitch.period[0]: {uniform: [6.0, 12.0]}       # [s]
  dock.motion.ship.pitch.phase[0]: {uniform: [-3.14159, 3.14159]}  # [rad]
  initial.position[0]: {uniform: [-0.5, 0.5]}     # [m]
  initial.position[1]: {uniform: [-0.5, 0.5]}     # [m]
  initial.position[2]: {uniform: [1.0, 2.5]}      # [m]
  initial.yaw: {uniform: [-3.14159, 3.14159]}     # [rad]
  wind.mean[0]: {uniform: [-2.0, 2.0]}            # [m/s]
  wind.mean[1]: {uniform: [-2.0, 2.0]}            # [m/s]
  wind.w20: {uniform: [1.0, 4.0]}                 # [m/s] gust intensity
  camera_sim.latency: {uniform: [0.05, 0.1]}      # [s]
  camera_sim.lighting.ambient: {uniform: [0.135, 0.45]}  # [-] 30-100 % light
  camera_sim.lighting.sun: {uniform: [0.165, 0.55]}      # [-]
  camera_sim.gain: {uniform: [0.8, 1.2]}          # [-]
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

flight:                      # the flight code: estimator, fusion, controller, stack
  # The deck rolls and pitches by up to 5 deg, so the prior's difference from the vision tilt is
  # mostly the deck's: the bias tracks it with a rate over ~15 frames (estimator/estimator.h
  # `tilting_board`; the gate wide enough to follow a 0.1 rad/s swing after a gap) and learns
  # from the two small markers too (all that is seen below ~0.6 m, where the cut happens; their
  # ~20 mrad tilt from a sheet that is not flat costs 4 mm at 0.2 m, a frozen deck tilt h * 0.1).
  estimator:
    prior_bias: {min_markers: 2, frames: 15, gate: 0.15, tilting_board: true}
  # Stiffer horizontal loop than the library default (controller/hover.cpp explains): it relies
  # on the fused estimate being IMU-propagated to the present (no latency left).
  controller:
    hover:
      xy: {kp: 0.32, ki: 0.30, kd: 0.36}   # [rad/m], [rad/(m s)], [rad s/m]
  # The board's own motion from the autopilot's GNSS-aided velocity (estimator/board_motion.h): its
  # acceleration fed forward, the cut timed on the heave (README "Moving dock").
  board_motion: {enabled: true}
  # The heave's acceleration (up to 0.33 m/s^2) is not in the fusion's model: as process noise
  # the vertical estimate keeps following vision, where without it a 5-9 cm lag near the deck
  # failed the 3-dof position gate and the horizontal updates went with it.
  fusion: {heave_accel_noise_density: 0.1}   # [m/s^2/sqrt(Hz)]
