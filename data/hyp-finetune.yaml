# Hyperparameters of the transfer-learning run in docs/model-card.md: the defaults
# (wtkit/detect/hyp_scratch_low.yaml, = YOLOv5 hyp.scratch-low) without warmup, because the
# head starts from trained weights (same classes) and the fine-tuning set is small.
warmup_epochs: 0.0
