# CPU default: a two-head 0.59 M-parameter CNN ("small": five stages of two 3x3 convolutions) at
# 128 x 128, trained from scratch for 30 epochs with a cosine learning rate, the minority class
# 'explored' weighted 4x in the cross-entropy. Chosen on the VALIDATION split of the shipped
# model's data set among the candidates in configs/experiments/ (table in docs/model.md,
# "Choosing the default"): tiny vs small, 96 vs 128 px, arbitrary-angle rotations on/off,
# explored_weight 2 vs 4. About 11 min of training on 3,513 maps on 2 CPU cores; ~3 ms per map
# on one core through ONNX, preprocessing included.
#   mapcomplete train --config configs/default.yaml --data DATA --out MODEL_DIR
model: small
task: two-head
image_size: 128
in_chans: 1
pretrained: null
freeze_blocks: 0
dropout: 0.1
lr: 1.0e-3
lr_schedule: cosine
lr_min_fraction: 0.02
weight_decay: 0.0
batch_size: 32
epochs: 30
patience: 0
monitor: val_loss
area_loss_weight: 1.0
explored_weight: 4.0
augment: true
zoom_max: 1.3
rotate_prob: 0.0
threshold: 0.5
seed: 0
num_threads: 2
num_workers: 0
cache_images: true
train_split: train
val_split: val
test_split: test
