# Training set of the shipped detector (docs/model-card.md): the 2000-image default dataset (seed 0)
# plus 1000 close-range views (data/close-range.yaml, seed 2), generated under data/ by:
#   wtkit gen-data --out data/turbines-seed0 --num-images 2000 --seed 0 --workers 2
#   wtkit gen-data --out data/close/train --config data/close-range.yaml --num-images 1000 --seed 2 \
#       --workers 2 --splits 0.9,0.1,0
# Both datasets number their images from 000000; evaluation identifies them by path (docs/eval.md).
path: .  # relative to this file's folder (data/)
train: [turbines-seed0/images/train, close/train/images/train]
val: [turbines-seed0/images/val, close/train/images/val]
test: turbines-seed0/images/test
nc: 3
names: [rotor, blade, tower]
