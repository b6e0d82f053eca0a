# Confidence-aware fusion (left-right consistency, texture SNR, matcher confidence, plus the paper's
# contrast and well-exposedness), exponents fitted on procedural scenes by:
#   mestereo fit_fusion fit.preset_path=conf/fusion/confident.yaml
# bad-2 (holes count as bad) on the held-out procedural scenes: levels=1 0.1250, levels=1 median 0.1166, levels=all 0.1381
_target_: mestereo.fusion.disparity_fusion.DisparityFusion
contrast: 0.0374
exposure: 1.2273
consistency: 0.4927
snr: 0.3689
confidence: 3.9671
sigma: 0.163
tau: 2.0296
window: 7
levels: 1
median_kernel: 3
method: median
response: srgb
learnable: false
fill: true       # what no exposure matched, filled edge-aware from the left images (false: NaN holes)
