# Inspection-environment settings for a machine that runs nothing else: the detector's forward
# pass uses every CPU core (the default, 1 thread, is safe on a machine shared with other jobs;
# see docs/env.md, "Speed"). Use with: wtkit train-policy --perception yolo --config data/env-idle-machine.yaml
detector_threads: 0
