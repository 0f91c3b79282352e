vehicle: ../../../assets/vehicles/ux4001.yaml
camera: ../../../assets/cameras/quickcam_messenger.yaml
board: ../../../assets/boards/default.board
dock:
  size: [0.5, 0.5, 0]
initial:
  position: [0, 0, 1]
duration: 10
