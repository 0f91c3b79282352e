vehicle: ../../../assets/vehicles/ux4001.yaml
camera: ../../../assets/cameras
board: ../../../assets/boards/default.board
initial:
  position: [0, 0, 1]
duration: 10
