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
trial.calib_focal_error: {normal: [0.0, 0.01], clip: [-0.03, 0.03]}  # [-] 1 % sigma
trial.calib_cx_error: {normal: [0.0, 2.0], clip: [-6, 6]}            # [px]
trial.calib_cy_error: {normal: [0.0, 2.0], clip: [-6, 6]}            # [px]
