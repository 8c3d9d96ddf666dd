# The reference setup of the paper: EfficientNet-B1 at 500 x 500, ImageNet weights, first
# layers frozen, Adam 1e-4, batch 8, 24 epochs, early stopping, flip/rotation/zoom augmentation.
# Meant for a GPU:  mapcomplete train --config configs/reference.yaml --data DATA --out MODEL_DIR \
#                     --device cuda --pretrained efficientnet_b1.pth
# ImageNet weights: a local timm state dict of efficientnet_b1 (nothing is downloaded); set
# 'pretrained' here or pass --pretrained FILE. Its 3-channel stem is summed to 1 channel.
model: efficientnet_b1
task: two-head            # the reference trained C and R separately; use task: classifier / regressor for that
image_size: 500
in_chans: 1
pretrained: null          # path to the ImageNet checkpoint (placeholder)
freeze_blocks: 4          # stem + stages 1-4 (12 of 23 MBConv blocks, ~ the first 200 Keras layers)
dropout: 0.2
lr: 1.0e-4
weight_decay: 0.0
batch_size: 8
epochs: 24
patience: 5
monitor: val_loss
area_loss_weight: 1.0
augment: true
zoom_max: 1.3
threshold: 0.5
seed: 0
num_threads: 2
num_workers: 2
cache_images: false       # 500 x 500 images: 250 kB each, decode per epoch instead
train_split: train
val_split: val
test_split: test
