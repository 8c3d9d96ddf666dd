# CPU default: a two-head 25 k-parameter CNN ("tiny") at 128 x 128, trained from scratch, with
# the minority class 'explored' weighted 4x in the cross-entropy. Chosen on the validation split of
# the shipped model's data set (docs/model.md, "Choosing the default"): against MobileNetV3-Small
# (5x slower per epoch, no better after 6 epochs) and against explored_weight 1 and 2. About 4 min
# of training on 3,513 maps on 2 CPU cores; inference ~1.5 ms/map on one core through ONNX.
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
