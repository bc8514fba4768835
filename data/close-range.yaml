# Scene ranges of close-range inspection views (docs/model-card.md): the rotor fills or overfills the
# frame, blades cut by the image border, as a UAV sees it between ~60 m and the 12-30 m stand-off
# of the inspection environment. Everything not listed keeps the defaults of
# wtkit/sim/default_scene.yaml (whose rotor_px stops at 600 px, a rotor fully in view).
camera:
  fov_deg: [60.0, 90.0]
  rotor_px: [350.0, 3000.0]   # apparent rotor diameter; up to 4.7x the image width
  log_uniform_size: true
  view_yaw_deg: [-60.0, 60.0] # in front of the rotor, where the inspection approach flies
  elevation_deg: [-15.0, 20.0]
  target_jitter: [0.0, 1.0]   # look-at point up to one rotor radius off the hub
  background_prob: 0.0
  min_distance_m: 10.0
