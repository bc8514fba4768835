# Scene ranges of the transfer-learning domain in docs/model-card.md: offshore turbines at dusk only.
# Everything not listed keeps the defaults of wtkit/sim/default_scene.yaml.
sky:
  kind_weights: [0.0, 0.0, 1.0, 0.0]  # clear, overcast, dusk, cloudy
environment:
  offshore_prob: 1.0
