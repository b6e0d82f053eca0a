# The primary config of `mestereo train`: the model (with its fusion), the training data (procedural
# scenes), the training settings and the image fusion its final evaluation uses. Pick a named run with
# experiment=<name> (conf/experiment/).
defaults:
  - base
  - model: du2cnn_compact
  - fusion: fixed
  - image_fusion: mertens
  - data: procedural
  - train: default
  - _self_                       # before the experiment, so that an experiment can set everything below
  - optional experiment: null

hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/train/${now:%Y-%m-%d}/${now:%H-%M-%S}
