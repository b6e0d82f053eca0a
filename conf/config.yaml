# Every group at once, for code and tests (mestereo.config.compose(): the method of conf/method.yaml plus
# the training groups). The apps do not compose this file: each has its own primary config holding only
# what it reads (demo.yaml, evaluate.yaml, infer.yaml, fit_fusion.yaml, train_app.yaml).
defaults:
  - method
  - model: du2cnn_compact
  - train: default
  - _self_
