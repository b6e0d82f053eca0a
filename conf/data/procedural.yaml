# Procedural scenes with exact disparity (textured, slanted, occluding layers; HDR radiance spread
# over `stops` stops), exposed as dataset.exposure says (conf/data/exposure/bracket.yaml): the CPU training set.
defaults:
  - exposure@dataset.exposure: bracket
  - _self_

name: procedural
dataset:
  _target_: mestereo.data.procedural.ProceduralStereo
  length: 2000
  height: 128
  width: 160
  seed: ${seed}
  exposure:
    stops: 4.0            # the span of an extra lighting preset (exposure.lighting), when one is set
    keep_original: false  # no original pair: the radiance is exposed
  stops: 8.0              # the span of the layers' radiance gains
  layers: [2, 5]
  min_disparity: null     # pixels; null: 0.02 of the width
  max_disparity: null     # pixels; null: 0.15 of the width
  background_slant: 0.1   # the background's disparity change across the image, as a share of the range
  thin_structures: 0.0    # share of the foreground layers that are thin: bars/wires, meshes, perforated plates, wheels
  thin_kinds: [bars, mesh, perforated, spokes]
  textureless: 0.0        # share of the layers with a flat albedo
  repetitive: 0.0         # share of the layers with stripes or a grid
  margin: 0.0             # px the right camera sees left of its image (.inf: all); left-border pixels keep their match
