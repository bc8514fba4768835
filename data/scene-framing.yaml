# data/scene-exposure.yaml with the framing of the UAV photographs (docs/real-photos.md, section 6):
# rotors 120-1200 px across at 640x480 instead of 40-600 and the other turbines of the farm at 1.2-4
# times the camera's distance instead of 1.3-8, so that rotor, blade and tower boxes have the
# photographs' sizes (median square root of the area fraction 0.22 / 0.08 / 0.07; photographs
# 0.20 / 0.08 / 0.07; docs/real/domain_gap.json).
camera:
  rotor_px: [120.0, 1200.0]
  blade_closeup_prob: 0.1
environment:
  ground_detail: [0.4, 1.2]
distractors:
  distance_factor: [1.2, 4.0]
pylons:
  prob: 0.4
effects:
  auto_exposure_prob: 0.8
  tone_contrast: [1.0, 1.8]
