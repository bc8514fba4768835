# data/close-range-exposure.yaml plus dry land (the land's colours turned 0-100 % of the way to
# dry soil and scrub; docs/real-photos.md, section 6).
camera:
  fov_deg: [60.0, 90.0]
  rotor_px: [350.0, 3000.0]
  log_uniform_size: true
  view_yaw_deg: [-60.0, 60.0]
  elevation_deg: [-15.0, 20.0]
  target_jitter: [0.0, 1.0]
  background_prob: 0.0
  min_distance_m: 10.0
  blade_closeup_prob: 0.3
environment:
  ground_detail: [0.4, 1.2]
  dry_land: [0.0, 1.0]
pylons:
  prob: 0.4
effects:
  auto_exposure_prob: 0.8
  tone_contrast: [1.0, 1.8]
