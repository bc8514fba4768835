# Scene ablation, arm "framing" (docs/real-photos.md, section 6): 900 + 450 training images of
# the default-type and close-range-type scenes of this arm, generated under data/ablation/framing by
# the commands of that section; the shipped detector continues 8 epochs on them.
path: ablation/framing  # relative to this file's folder (data/)
train: [default/images/train, close/images/train]
val: [default/images/val, close/images/val]
nc: 3
names: [rotor, blade, tower]
