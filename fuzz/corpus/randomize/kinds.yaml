camera_sim.gain: {loguniform: [0.5, 2.0]}
controller.landing.max_final_retries: {integer: [1, 4]}
estimator.noise.single_marker_factor: {uniform: [1, 8]}
