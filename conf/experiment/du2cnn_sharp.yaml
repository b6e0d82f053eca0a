# @package _global_
# The run that trains the learned backend (conf/model/du2cnn_sharp.yaml) on the harder procedural scenes
# (conf/data/procedural_hard.yaml: thin structures, textureless and repetitive layers, every match kept)
# with right-view augmentation, in chunks:
#   mestereo train experiment=du2cnn_sharp hydra.run.dir=runs/du2cnn_sharp train.max_minutes=30      # chunk 1
#   mestereo train experiment=du2cnn_sharp hydra.run.dir=runs/du2cnn_sharp train.resume=runs/du2cnn_sharp train.max_minutes=45   # chunk 2, exactly where chunk 1 stopped
# Each chunk stops cleanly after max_minutes and the next continues exactly where it stopped; the
# exported weights' JSON records the commands, the steps and the machine.
defaults:
  - override /model: du2cnn_sharp
  - override /fusion: fixed
  - override /data: procedural_hard

seed: 0

data:
  dataset:
    length: 200000
    height: 160
    width: 320
    exposure:
      evs: [-1.0, 0.0, 1.0]
    min_disparity: 1.0
    max_disparity: 90.0
    background_slant: 0.5

train:
  max_steps: 1700
  batch_size: 6
  lr: 1.0e-3
  weight_decay: 1.0e-5
  warmup_steps: 50
  min_lr: 0.05
  threads: 1
  num_workers: 1
  checkpoint_every: 250
  evaluate: false             # the test scene is scored afterwards, never during training
  export: null
  loss:
    l1: 1.0
    ssim: 0.5
    grad: 0.5
  loss_weights:
    sequence: 1.0
    gamma: 0.9
  augment:
    crop: [128, 256]
    exposures: 1
    keep_border: true
    right_vshift: 0.3
    right_blur: 0.3
    right_color: 0.3
    right_eraser: 0.3
    right_noise: 0.3
  validation:
    count: 8
