vehicle: ../../../assets/vehicles/ux4001.yaml
camera: ../../../assets/cameras/quickcam_messenger.yaml
board: ../../../assets/boards/default.board
physics:
  rate: 1.0e12
initial:
  position: [0, 0, 1]
duration: 10
