# The default scene plus the two changes the real photographs asked for (docs/real-photos.md,
# section 6): power lines on lattice pylons in 40 % of the images and blade close-ups (the camera
# 4-30 m from a point on one blade) in 10 %.
camera:
  blade_closeup_prob: 0.1
pylons:
  prob: 0.4
