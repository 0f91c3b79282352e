vehicle: ../../../assets/vehicles/ux4001.yaml
camera: ../../../assets/cameras/quickcam_messenger.yaml
board: ../../../assets/boards/default.board
dock:
  motion:
    path: {x: [1.0, 2.0], y: [0.0, 1.0], speed: [0.5]}
initial:
  position: [0, 0, 1]
duration: 10
