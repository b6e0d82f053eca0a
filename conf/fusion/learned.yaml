# The learned fusion (mestereo.fusion.learned.LearnedFusion, docs/fusion.md): a small CNN shared by the
# exposures, with the confidence measures as its inputs, says where each exposure is right. Its weights
# (mestereo/weights/learned_fusion_sgbm.safetensors) were fitted with SGBM on procedural scenes by
#   mestereo fit_fusion fusion=learned
# and chosen on held-out procedural scenes; the JSON beside them holds the command, data and scores.
# backend=sgbm_wls has its own weights: fusion=learned_sgbm_wls.
_target_: mestereo.fusion.learned.LearnedFusion
weights: learned_fusion_sgbm
consistency: true
method: mean       # the blend: mean (the weighted mean) or median (the weighted median)
residual: false
channels: [8, 16]
window: 7
response: srgb
sigma: 0.2
tau: 1.0
fill: true         # what no exposure matched, filled edge-aware from the left images (false: NaN holes)
fill_sigma: 0.1
