# Procedural scenes made harder for the learned stereo network (docs/data.md): thin structures (bars and
# wires, meshes, perforated plates, spoked wheels), textureless and repetitive layers, and a right camera
# that sees everything left of its image, so that no left pixel loses its match at the border. Pair it
# with train.augment.keep_border=true (crops keep those matches) and the right-view augmentations.
defaults:
  - procedural
  - _self_

name: procedural_hard
dataset:
  layers: [2, 6]
  thin_structures: 0.5
  textureless: 0.15
  repetitive: 0.15
  margin: .inf
