# SceneFlow FlyingThings3D: root/frames_{clean,final}pass/{TRAIN,TEST}/{A,B,C}/NNNN/{left,right}/*.png
# and root/disparity/...; exposures simulated around each frame (data.dataset.exposure,
# conf/data/exposure/bracket.yaml).
defaults:
  - exposure@dataset.exposure: bracket
  - _self_

name: sceneflow
root: ???
dataset:
  _target_: mestereo.data.sceneflow.SceneFlow
  root: ${data.root}
  pass_: clean
  split: test
  seed: ${seed}
