# data/scene-transfer.yaml plus fine ground detail (scrub, stones and soil at full resolution,
# contrast 0.4-1.2; docs/real-photos.md, section 6): power lines in 40 % of the images, blade
# close-ups in 10 %.
camera:
  blade_closeup_prob: 0.1
environment:
  ground_detail: [0.4, 1.2]
pylons:
  prob: 0.4
