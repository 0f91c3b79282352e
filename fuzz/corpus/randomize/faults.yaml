faults.camera_dead_after: {uniform: [5, 20]}
trial.calib_k1_error: {normal: [0, 0.01]}
