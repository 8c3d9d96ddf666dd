# CPU default: a two-head "tiny" CNN (25 k parameters) at 128 x 128, trained from scratch.
# Chosen by benchmarks/bench_backbones.py (docs/model.md): on the data available it beat
# MobileNetV3-Small (0.50/1.00) at 96-160 px in validation accuracy and area error, trains in
# minutes per epoch on 2 CPU cores and predicts in ~2 ms/map (ONNX, one core). Before shipping,
# rerun the comparison on the full data set; if a MobileNet wins there, set model: to it.
#   mapcomplete train --config configs/default.yaml --data DATA --out MODEL_DIR
model: tiny
task: two-head
image_size: 128
in_chans: 1
pretrained: null
freeze_blocks: 0
dropout: 0.1
lr: 1.0e-3
weight_decay: 0.0
batch_size: 32
epochs: 20
patience: 4
monitor: val_loss
area_loss_weight: 1.0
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
