# CPU default: a two-head MobileNetV3-Small at 128 x 128, trained from scratch.
# Chosen by benchmarks/bench_backbones.py (docs/model.md): about 1 h for 12 epochs on
# ~8,000 maps on 2 CPU cores; inference ~ 3 ms/map on one core through ONNX.
#   mapcomplete train --config configs/default.yaml --data DATA --out MODEL_DIR
model: mobilenetv3_small_100
task: two-head
image_size: 128
in_chans: 1
pretrained: null
freeze_blocks: 0
dropout: 0.1
lr: 1.0e-3
weight_decay: 0.0
batch_size: 32
epochs: 12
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
