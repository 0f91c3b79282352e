vehicle: ../../../assets/vehicles/ux4001.yaml
camera: ../../../assets/cameras/quickcam_messenger.yaml
board: ../../../assets/boards/default.board
trial:
  landing_control: px4
initial:
  position: [0, 0, 1]
duration: 10
