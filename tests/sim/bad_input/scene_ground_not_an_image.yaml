vehicle: ../../../assets/vehicles/ux4001.yaml
camera: ../../../assets/cameras/quickcam_messenger.yaml
board: ../../../assets/boards/default.board
initial:
  position: [0, 0, 1]
camera_sim:
  ground: {type: image, image: ../../../scenes/landing.yaml}
duration: 10
