# Training hyperparameters: the defaults of `wtkit train-detector`.
# Values equal the YOLOv5 v7.0 low-augmentation set (data/hyps/hyp.scratch-low.yaml, used for the
# n/s models); the albumentations probabilities equal the ones YOLOv5 hard-codes in its
# Albumentations class. Keys and meanings: docs/training.md.
lr0: 0.01  # initial learning rate (SGD)
lrf: 0.01  # final learning rate = lr0 * lrf
momentum: 0.937  # SGD momentum (nesterov)
weight_decay: 0.0005  # applied to conv/linear weights only, scaled by batch * accumulate / 64
warmup_epochs: 3.0  # warmup length in epochs (at least 100 iterations)
warmup_momentum: 0.8  # momentum at the start of warmup
warmup_bias_lr: 0.1  # learning rate of the bias group at the start of warmup
box: 0.05  # box (CIoU) loss gain
cls: 0.5  # class loss gain
cls_pw: 1.0  # class BCE positive weight
obj: 1.0  # objectness loss gain
obj_pw: 1.0  # objectness BCE positive weight
iou_t: 0.20  # kept for file compatibility; the loss does not use it
anchor_t: 4.0  # target-anchor width/height ratio threshold
fl_gamma: 0.0  # focal loss gamma (0 = plain BCE)
hsv_h: 0.015  # hue gain (fraction)
hsv_s: 0.7  # saturation gain (fraction)
hsv_v: 0.4  # value gain (fraction)
degrees: 0.0  # rotation (+/- degrees)
translate: 0.1  # translation (+/- fraction)
scale: 0.5  # scale gain (+/- fraction)
shear: 0.0  # shear (+/- degrees)
perspective: 0.0  # perspective (+/- fraction)
flipud: 0.0  # vertical flip probability
fliplr: 0.5  # horizontal flip probability
mosaic: 1.0  # mosaic probability
mixup: 0.0  # mixup probability
copy_paste: 0.0  # segment copy-paste probability (needs segments; not supported, must be 0)
blur: 0.01  # albumentations Blur probability
median_blur: 0.01  # albumentations MedianBlur probability
to_gray: 0.01  # albumentations ToGray probability
clahe: 0.01  # albumentations CLAHE probability
