vehicle: ../../../assets/vehicles/ux4001.yaml
camera: ../../../assets/cameras/quickcam_messenger.yaml
board: ../../../assets/boards/default.board
dock:
  motion:
    ship:
      heave: {amplitude: [0.3, 0, 0], period: [0.0, 10, 10]}
initial:
  position: [0, 0, 1]
duration: 10
