# The HDR half of 3D HDR content: how the left view's bracket becomes a radiance map (mestereo.hdr).
# The response is recovered from the bracket (calibrate_debevec with these settings) and merged with Debevec's
# method by HDRMerge(learnable=True): the log response is an nn.Parameter (increasing by construction) that
# training in Python can refine. The apps do not train it: they merge as hdr=debevec does, with the recovered
# response made increasing (every step at least 1e-4 in log; where it already is, the same radiance to float rounding).
calibrate:
  samples: 70
  smoothness: 10.0
merge:
  _target_: mestereo.hdr.HDRMerge
  method: debevec
  learnable: true
tonemap:  # the tone-mapped preview (fused_radiance.png, the overview)
  _target_: mestereo.hdr.ReinhardTonemap
  key: 0.18  # the grey the log-average luminance maps to
  white: null  # the scaled luminance shown as white; null: the image's brightest
exr: null  # also write .exr: null = when the openexr package is installed
