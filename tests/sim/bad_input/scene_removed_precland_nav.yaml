vehicle: ../../../assets/vehicles/ux4001.yaml
camera: ../../../assets/cameras/quickcam_messenger.yaml
board: ../../../assets/boards/default.board
trial: {landing_control: autopilot_precland}
precland:
  pld_max_srch: 3
  nav_vel_sigma: 0.1
initial:
  position: [0, 0, 1]
duration: 10
