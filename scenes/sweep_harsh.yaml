# Monte Carlo sweep, a harsh camera world (issue 15): sweep_windy's conditions (Dryden gusts,
# light at 30-100 %, 10 % dropped frames, 50-100 ms latency, the error budget) with starts up to
# 4 m high and up to 1 m off, and the camera's harsher effects randomised together: rolling
# shutter, auto-exposure, the vehicle's shadow from a random sun, glare on the sheet, look-alike
# markers and squares around the dock, leaves and a cable over the sheet, and the ground's type.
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
  w20: 3.0                   # [m/s] moderate Dryden turbulence (randomised below)

camera_sim:
  drop_probability: 0.1      # [-] 10 % of frames lost
  latency: 0.075             # [s] randomised below
  readout_time: 0.0          # [s] randomised below
  auto_exposure_tau: 0.0     # [s] randomised below
  lighting:
    ambient: 0.45            # [-] randomised below (30-100 % of nominal)
    sun: 0.55                # [-]
    shadow_depth: 0.0        # [-] randomised below
    gloss: 0.0               # [-] randomised below
    sun_direction: [0.3, 0.2, 1.0]  # [-] x, y randomised below
  clutter: {size_min: 0.04, size_max: 0.2, radius: 2.0}  # counts randomised below

duration: 120.0              # [s]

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
    # A leaf or a cable over the sheet merges with a marker's border or covers its code, and
    # ArUco drops the marker: look again where the pose puts it (estimator/detector.h).
    recovery: {enabled: true}
  # Stiffer horizontal loop than the library default (controller/hover.cpp explains): it relies
  # on the fused estimate being IMU-propagated to the present (no latency left).
  controller:
    hover:
      xy: {kp: 0.32, ki: 0.30, kd: 0.36}   # [rad/m], [rad/(m s)], [rad s/m]
    # With the GNSS hold below the blind flight does not drift, so it may search longer and
    # higher: the acquire turns for 15 s before its last resort, and the climb-search climbs
    # 1.5 m, where a cable across the sheet is narrower than the closing's kernel.
    landing: {acquire_timeout: 15.0, search_climb: 1.5}   # [s], [m]
  # Blind flight (the board lost under a cable or the shadow, or not yet found) holds over where
  # the board was last seen on the autopilot's GNSS-aided position, instead of drifting with the
  # gusts on the learnt trim (controller/landing.h "Blind flight"). A fused velocity 0.5 m/s from
  # the autopilot's (baro climb, GNSS) for 0.3 s is a fusion started on wrong fixes: it is reset.
  stack: {blind_gnss: true, max_velocity_disagreement: 0.5}   # [m/s]

randomize:
  initial.position[0]: {uniform: [-0.7, 0.7]}     # [m] up to 1 m off
  initial.position[1]: {uniform: [-0.7, 0.7]}     # [m]
  initial.position[2]: {uniform: [1.0, 4.0]}      # [m]
  initial.yaw: {uniform: [-3.14159, 3.14159]}     # [rad]
  wind.mean[0]: {uniform: [-2.0, 2.0]}            # [m/s]
  wind.mean[1]: {uniform: [-2.0, 2.0]}            # [m/s]
  wind.w20: {uniform: [1.0, 4.0]}                 # [m/s] gust intensity
  camera_sim.latency: {uniform: [0.05, 0.1]}      # [s]
  camera_sim.lighting.ambient: {uniform: [0.135, 0.45]}  # [-] 30-100 % light
  camera_sim.lighting.sun: {uniform: [0.165, 0.55]}      # [-]
  camera_sim.gain: {uniform: [0.8, 1.2]}          # [-]
  # The harsher camera (sim/renderer.h, sim/camera_sim.h).
  camera_sim.readout_time: {uniform: [0.0, 0.03]}             # [s] rolling shutter
  camera_sim.auto_exposure_tau: {choice: [0.0, 0.2, 0.5]}     # [s] 0: fixed gain
  camera_sim.lighting.sun_direction[0]: {uniform: [-0.6, 0.6]}  # [-] z = 1: up to ~40 deg off
  camera_sim.lighting.sun_direction[1]: {uniform: [-0.6, 0.6]}  # [-]
  camera_sim.lighting.shadow_depth: {uniform: [0.0, 0.8]}     # [-]
  camera_sim.lighting.gloss: {uniform: [0.0, 1.5]}            # [-] glare
  camera_sim.lighting.gloss_width: {uniform: [0.02, 0.1]}     # [rad]
  camera_sim.clutter.markers: {integer: [0, 20]}              # [-] ids not on the board
  camera_sim.clutter.squares: {integer: [0, 20]}              # [-]
  camera_sim.clutter.leaves: {integer: [0, 2]}                # [-] occluders over the sheet
  camera_sim.clutter.cables: {integer: [0, 1]}                # [-]
  camera_sim.ground.type: {choice: [clouds, grass, concrete, asphalt]}  # recorded as 0-3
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
