# Shipped default (2026-12-15): the two-head 0.59 M-parameter CNN "small" at 128 x 128 with the
# 'open-frontier' resize rule (doorways into unexplored regions stay open when a large building is
# shrunk to 128 px), trained from scratch for 20 epochs (cosine) on generated buildings (78, the
# earlier default's set, simulator version 3) merged with the real training buildings of
# configs/realmaps-split.yaml (52 floors: XML plans, KTH floors, SLAM maps). Chosen on the
# REAL-BUILDING VALIDATION split against the same recipe with the plain resize rule and the
# previous default (docs/model.md, "Real buildings"). Recipe: scripts/build_default_model.sh.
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
