# data/close-range.yaml plus power lines on lattice pylons in 40 % of the images
# (docs/real-photos.md, section 6).
camera:
  fov_deg: [60.0, 90.0]
  rotor_px: [350.0, 3000.0]
  log_uniform_size: true
  view_yaw_deg: [-60.0, 60.0]
  elevation_deg: [-15.0, 20.0]
  target_jitter: [0.0, 1.0]
  background_prob: 0.0
  min_distance_m: 10.0
pylons:
  prob: 0.4
