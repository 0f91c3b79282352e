vehicle: ../../../assets/vehicles/ux4001.yaml
camera: ../../../assets/cameras/quickcam_messenger.yaml
board: ../../../assets/boards/default.board
dock:
  motion:
    velocity: {speed: 1.0}
    circle: {speed: 1.0, turn_rate: 0.1}
initial:
  position: [0, 0, 1]
duration: 10
