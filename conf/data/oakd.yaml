# Rectified OAK-D pairs without ground truth (the layout of the stereodemo package's datasets/oak-d):
# root/<name>_left.png, root/<name>_right.png, optional root/stereodemo_calibration.json.
# mestereo evaluate scores them by agreement with SGBM's left-right consistent pixels.
name: oakd
root: ???
dataset:
  _target_: mestereo.data.oakd.OakDPairs
  root: ${data.root}
  calib: null
