initial.position[2]: {uniform: [1.0, 2.5]}
wind.mean[0]: {normal: [0.0, 0.5], clip: [-1, 1]}
camera_sim.drop_probability: {choice: [0.0, 0.1]}
