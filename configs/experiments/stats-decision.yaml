# Candidate 'stats-decision' (docs/model-choices.md, "Real buildings: metric statistics"): p_explored from a linear
# classifier of the map-v1 statistics alone, the image classifier trained beside it for saliency, Â from image +
# statistics; explored_weight 1, 14 epochs, the epoch of the lowest validation area error kept.
#   mapcomplete train --config configs/experiments/stats-decision.yaml --data DATA --out runs/stats-decision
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
epochs: 14
patience: 0
monitor: val_area_mae
area_loss_weight: 1.0
explored_weight: 1.0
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
resize: open-frontier
stats: map-v1
decision: stats
