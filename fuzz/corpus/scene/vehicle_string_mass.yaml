# UAVision UX-4001 mini with the Paparazzi autopilot (thesis vehicle; SPEC §3.3 defaults).
# Frames: B is FLU (x front, y left, z up) with its origin at the centre of mass (SPEC §2).
# Units are SI; each value states its unit and accepted range. Unknown keys are errors.

mass: "heavy"                       # [kg] total mass, (0, 100]; required
inertia: [0.0105, 0.0105, 0.019] # [kg m^2] principal moments Ixx, Iyy, Izz in B, each (0, 100]; required

rotors:                          # thesis Eq. 2.11, rotor 1 front, 2 right, 3 rear, 4 left
  thrust_coefficient: 8.0e-6     # b [N s^2], thrust = b Omega^2, (0, 1]; required
  drag_coefficient: 2.0e-7       # d [N m s^2], reaction torque = d Omega^2, (0, 1]; required
  arm_length: 0.2                # l [m] CM to rotor axis, (0, 5]; required
  omega_min: 0.0                 # [rad/s] lowest rotor speed, [0, 1e5]; default 0
  omega_max: 900.0               # [rad/s] highest rotor speed, (omega_min, 1e5]; required
  motor_time_constant: 0.03      # [s] first-order motor lag, [0, 1] (0: none); default 0.03

linear_drag: 0.1                 # [N s/m] drag force -c (v_G - wind_G), [0, 100]; default 0.1

camera_mount:
  position: [0.0, 0.0, -0.05]    # [m] camera centre p_B_C in B, each [-2, 2], z < 0 (below the CM);
                                 # orientation fixed: looking down, image top = front (SPEC §2)

landing_gear:                    # four spherical feet at (±spread, ±spread) in B
  drop: 0.08                     # [m] feet's lowest point below the camera (thesis 3.5.1), (0, 0.5]
  spread: 0.12                   # [m] |x| = |y| of each foot in B, (0, 1]
  foot_radius: 0.01              # [m] foot sphere radius, (0, 0.05], <= drop
  friction: 0.9                  # [-] Coulomb friction of the feet (times the dock's), [0, 2]
  restitution: 0.0               # [-] bounciness of the feet, [0, 1]

autopilot:                       # noisy inner attitude loop (sim/autopilot.h; thesis 5.6-5.7)
  rate: 500.0                    # [Hz] loop rate, (0, 1e4]
  attitude_kp: 150.0             # [1/s^2] angle error -> angular acceleration, (0, 1e4]
  attitude_ki: 250.0             # [1/s^3] integral of the angle error, [0, 1e5]
  attitude_kd: 35.0              # [1/s] body rate -> angular acceleration (damping), [0, 1e3]
  attitude_i_limit: 0.5          # [rad s] anti-windup bound on each angle integral, (0, 100]
  yaw_rate_kp: 10.0              # [1/s] yaw rate error -> yaw acceleration, (0, 1e3]
  yaw_rate_ki: 5.0               # [1/s^2] integral of the yaw rate error, [0, 1e4]
  yaw_rate_i_limit: 1.0          # [rad] anti-windup bound on the yaw rate integral, (0, 100]
  noise:
    attitude_sigma: 0.005        # [rad] stationary sigma of the roll/pitch estimate error, [0, 0.2]
    attitude_tau: 0.05           # [s] its correlation time, (0, 100]
    rate_sigma: 0.0076           # [rad/s] white body-rate noise per loop sample, [0, 1]
    rotor_speed_sigma: 0.005     # [-] relative white rotor-speed jitter per sample, [0, 0.1]
    drift_initial_sigma: 0.005   # [rad] sigma of the initial pitch bias, [0, 0.2]
    drift_rate: 0.0005           # [rad/s] growth rate of the pitch bias (signed), [-0.1, 0.1]
    drift_limit: 0.03            # [rad] bound on |pitch bias|, [0, 0.5]

imu:                             # gyro + accelerometer at the CM (sim/imu.h; RotorS ADIS16448 figures)
  rate: 200.0                    # [Hz] sample rate, (0, 1e4]
  gyro_noise_density: 3.39e-4    # [rad/s/sqrt(Hz)] white noise, [0, 1]
  gyro_bias_random_walk: 3.88e-5 # [rad/s^2/sqrt(Hz)] bias diffusion, [0, 1]
  gyro_bias_correlation_time: 1000.0  # [s] bias Gauss-Markov time, (0, 1e9]
  gyro_turn_on_bias_sigma: 8.7e-3     # [rad/s] per-trial constant bias sigma, [0, 1]
  accel_noise_density: 4.0e-3    # [m/s^2/sqrt(Hz)] white noise, [0, 10]
  accel_bias_random_walk: 6.0e-3 # [m/s^3/sqrt(Hz)] bias diffusion, [0, 10]
  accel_bias_correlation_time: 300.0  # [s] bias Gauss-Markov time, (0, 1e9]
  accel_turn_on_bias_sigma: 0.196     # [m/s^2] per-trial constant bias sigma, [0, 10]
