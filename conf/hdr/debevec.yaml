# The HDR half of 3D HDR content: how the left view's bracket becomes a radiance map (mestereo.hdr).
# The response is recovered from the bracket (calibrate_debevec with these settings) and merged with Debevec's method.
calibrate:
  samples: 70
  smoothness: 10.0
merge:
  _target_: mestereo.hdr.HDRMerge
  method: debevec
  learnable: false
tonemap:  # the tone-mapped preview (fused_radiance.png, the overview)
  _target_: mestereo.hdr.ReinhardTonemap
  key: 0.18  # the grey the log-average luminance maps to
  white: null  # the scaled luminance shown as white; null: the image's brightest
exr: null  # also write .exr: null = when the openexr package is installed
