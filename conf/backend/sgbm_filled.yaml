# OpenCV SGBM with the classical fill of its holes: where the left-right check rejected a match (mostly
# occlusions), the pixel takes the background of its row, the rule the guided network's preset applies to its
# output (conf/backend/du2cnn_guided.yaml), here without a network. Dense wherever a row nearby has a match.
defaults:
  - sgbm
  - _self_

holes: background
