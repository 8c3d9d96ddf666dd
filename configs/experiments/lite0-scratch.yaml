# Candidate 'lite0-scratch' (docs/model-experiments.md, "Pretrained backbone"): the pair of lite0-pretrained.yaml,
# the same EfficientNet-Lite0 and recipe from random weights and with nothing frozen (frozen random
# filters would only handicap it); every other key is the same, so the two runs on one data set
# measure what the ImageNet weights bring.
#   mapcomplete train --config configs/experiments/lite0-scratch.yaml --data DATA --out runs/lite0-scratch
model: efficientnet_lite0
task: two-head
image_size: 128
in_chans: 1
pretrained: null
freeze_blocks: 0
dropout: 0.2
lr: 3.0e-4
lr_schedule: cosine
lr_min_fraction: 0.02
weight_decay: 0.0
batch_size: 32
epochs: 15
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
resize: open-frontier  # the shipped model's image rule (doorways stay open at 0.5 m pixels)
