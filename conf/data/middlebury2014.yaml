# Middlebury 2014: root/<Scene>/{im0.png, im1.png, disp0.pfm, calib.txt}; exposures simulated
# around each original pair (kept unchanged as EV 0; data.dataset.exposure, conf/data/exposure/bracket.yaml).
# downsample=4 gives quarter size.
defaults:
  - exposure@dataset.exposure: bracket
  - _self_

name: middlebury2014
root: ???
dataset:
  _target_: mestereo.data.middlebury.Middlebury2014
  root: ${data.root}
  right_image: im1
  seed: ${seed}
  downsample: 1
