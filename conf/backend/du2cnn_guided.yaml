# The learned backend with hints: the shipped network (conf/backend/du2cnn.yaml) given OpenCV SGBM's
# left-right-checked disparity as sparse hints (Guided Stereo Matching; conf/model/du2cnn_sharp.yaml,
# `guidance`). The same weights as backend=du2cnn, which runs them without hints.
defaults:
  - du2cnn
  - _self_

hints: true
