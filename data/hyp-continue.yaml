# Continuing a trained detector (docs/model-card.md, versions 2 and 3): the defaults
# (wtkit/detect/hyp_scratch_low.yaml) with a one-epoch warmup, since the model is already trained.
warmup_epochs: 1.0
