# data/scene-detail.yaml plus the camera's automatic exposure (docs/real-photos.md, section 6): in
# 80 % of the images the mean luminance is scaled to 0.37-0.45, the band of the photographs, with a
# tone curve of contrast 1.0-1.8 about it (the photographs have about twice the renders' RMS contrast).
camera:
  blade_closeup_prob: 0.1
environment:
  ground_detail: [0.4, 1.2]
pylons:
  prob: 0.4
effects:
  auto_exposure_prob: 0.8
  tone_contrast: [1.0, 1.8]
