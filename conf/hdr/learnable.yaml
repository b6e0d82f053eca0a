# The HDR half of 3D HDR content: how the left view's bracket becomes a radiance map (mestereo.hdr).
# The response is recovered from the bracket (calibrate_debevec with these settings) and merged with Debevec's
# method; the log response is an nn.Parameter (increasing by construction) that training can refine.
calibrate:
  samples: 70
  smoothness: 10.0
merge:
  _target_: mestereo.hdr.HDRMerge
  method: debevec
  learnable: true
tonemap:
  _target_: mestereo.hdr.ReinhardTonemap
  key: 0.18
exr: null  # also write .exr: null = when the openexr package is installed
