# The default scene plus power lines on lattice pylons in 40 % of the images (the distractor the
# real photographs showed missing; docs/real-photos.md, section 6). Everything not listed keeps the
# defaults of wtkit/sim/default_scene.yaml.
pylons:
  prob: 0.4
