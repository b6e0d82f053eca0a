# @package _global_
# The run that made the shipped weights mestereo/weights/du2cnn_compact.safetensors (2-core CPU, 1 thread
# + 1 data worker, under 60 min):
#   mestereo train experiment=du2cnn_compact_shipped
# Procedural scenes of 128x192 with disparities of 2-40 px (slanted backgrounds reach up to ~64 px at a
# corner: 3 % of the pixels lie above 40), 3 exposures rendered, 2 of them (re-exposed) per item, 96x160
# crops. Its disparities are pixels: conf/backend/du2cnn.yaml runs it at two thirds of the input size,
# where the sample's 7-60 px become 5-40 px.
defaults:
  - override /model: du2cnn_compact
  - override /fusion: fixed

seed: 0

data:
  dataset:
    length: 100000
    height: 128
    width: 192
    min_disparity: 2.0
    max_disparity: 40.0
    background_slant: 1.0   # backgrounds that slant like a floor or a wall

train:
  max_steps: 6000
  batch_size: 4
  lr: 1.0e-3
  warmup_steps: 100
  threads: 1
  num_workers: 1
  checkpoint_every: 500
  max_minutes: 58             # safety net on a busy machine; the shipped run's step count is in the JSON
  evaluate: false             # scored afterwards with: mestereo evaluate backend=du2cnn
  export: mestereo/weights/du2cnn_compact.safetensors
  augment:
    crop: [96, 160]
    exposures: 2
  validation:
    count: 8

hydra:
  run:
    dir: runs/du2cnn_compact_shipped
