initial.position[0]: {uniform: [0, 1]}
initial.position[0]: {uniform: [5, 6]}
