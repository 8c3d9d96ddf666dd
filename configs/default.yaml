# Shipped default (2026-12-15, third model of the day): the two-head 0.59 M-parameter CNN
# "small" at 128 x 128 with the 'open-frontier' resize rule and the metric side input 'map-v2': the 18
# frontier / unknown-pocket statistics of map-v1 (mapcomplete.grid.stats) and 5 doorway statistics
# (mapcomplete.grid.doors: doors that open onto a wide unknown space, unseen rooms behind them), all in
# metres. decision 'stats': p_explored comes from a linear classifier of the normalised statistics alone
# (the image classifier is trained beside it and drives saliency); Â from image + statistics. Trained
# from scratch, 14 epochs (cosine), on generated buildings (78, simulator version 3) merged with the
# real training buildings of configs/realmaps-split.yaml (52 floors); the epoch of the lowest
# validation area error is kept. Chosen on the REAL-BUILDING VALIDATION split by the written rule of
# docs/model.md ("Real buildings: doorway statistics") against the map-v1 model and two variants
# trained with room-missing / corner case maps (configs/experiments/doors-decision.yaml is the same
# recipe). Recipe: scripts/build_default_model.sh. Retrained in the thirteenth session (`fp`: the front laser
# set-up corrected) and the fifteenth (`fpv`, shipped: the SLAM training floors explored with the simulator's
# beams ending at their unknown, --slam-void unseen; docs/model-choices.md); the config is unchanged.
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
stats: map-v2
decision: stats
