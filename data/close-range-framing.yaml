# data/close-range-exposure.yaml unchanged (the close-range views already have the photographs' framing);
# the arm "framing" changes only its default-type scenes (data/scene-framing.yaml).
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
pylons:
  prob: 0.4
effects:
  auto_exposure_prob: 0.8
  tone_contrast: [1.0, 1.8]
