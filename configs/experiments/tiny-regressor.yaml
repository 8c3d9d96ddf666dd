# Candidate 'tiny-regressor' of the default-model comparison (docs/model-choices.md, "Choosing the default").
#   mapcomplete train --config configs/experiments/tiny-regressor.yaml --data DATA --out runs/tiny-regressor
model: tiny
task: regressor
image_size: 128
in_chans: 1
pretrained: null
freeze_blocks: 0
dropout: 0.1
lr: 1.0e-3
weight_decay: 0.0
batch_size: 32
epochs: 30
patience: 6
monitor: val_loss
area_loss_weight: 1.0
explored_weight: 4.0
augment: true
zoom_max: 1.3
threshold: 0.5
seed: 0
num_threads: 2
num_workers: 0
cache_images: true
train_split: train
val_split: val
test_split: test
