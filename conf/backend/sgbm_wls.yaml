# OpenCV SGBM followed by OpenCV's left-right WLS filter (opencv-contrib's ximgproc, the `cv` extra):
# conf/backend/sgbm.yaml with wls on. Edge-aware and dense where any confident match reaches.
defaults:
  - sgbm
  - _self_

wls: true
