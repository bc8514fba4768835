# data/scene-exposure.yaml plus dry land (docs/real-photos.md, section 6): the land's green
# fields turned 0-100 % of the way to dry soil and scrub of the same brightness (the WTA
# photographs' Mediterranean hills are ochre, grey and olive, the renders' fields bright green).
camera:
  blade_closeup_prob: 0.1
environment:
  ground_detail: [0.4, 1.2]
  dry_land: [0.0, 1.0]
pylons:
  prob: 0.4
effects:
  auto_exposure_prob: 0.8
  tone_contrast: [1.0, 1.8]
