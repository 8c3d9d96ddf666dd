# Candidate 'real-small-open' of the real-building model comparison (docs/model-choices.md, "Real buildings"): the default
# recipe trained on generated + real training buildings, resize rule 'open-frontier'.
#   mapcomplete train --config configs/experiments/real-small-open.yaml --data DATA --out runs/real-small-open
model: small
task: two-head
image_size: 128
in_chans: 1
pretrained: null
freeze_blocks: 0
dropout: 0.1
lr: 1.0e-3
lr_schedule: cosine
weight_decay: 0.0
batch_size: 32
epochs: 20
patience: 0
monitor: val_loss
area_loss_weight: 1.0
explored_weight: 4.0
augment: true
zoom_max: 1.3
rotate_prob: 0.0
threshold: 0.5
seed: 0
num_threads: 1  # two candidates trained side by side on the 2 cores
num_workers: 0
cache_images: true
train_split: train
val_split: val
test_split: test
resize: open-frontier
