# Shipped default (2026-12-15, second model of the day): the two-head 0.59 M-parameter CNN "small" at
# 128 x 128 with the 'open-frontier' resize rule and the metric side input 'map-v1' (18 frontier /
# unknown-pocket statistics in metres, mapcomplete.grid.stats). decision 'stats': p_explored comes
# from a linear classifier of the normalised statistics alone (the image classifier is trained
# beside it and drives saliency); Â from image + statistics. Trained from scratch, 14 epochs (cosine),
# on generated buildings (78, simulator version 3) merged with the real training buildings of
# configs/realmaps-split.yaml (52 floors); the epoch of the lowest validation area error is kept.
# Chosen on the REAL-BUILDING VALIDATION split against the previous default and the joint variant
# (configs/experiments/stats-joint.yaml); docs/model.md, "Real buildings: metric statistics".
# Recipe: scripts/build_default_model.sh.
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
