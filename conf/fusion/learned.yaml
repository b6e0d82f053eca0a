# The learned fusion (mestereo.fusion.learned.LearnedFusion, docs/fusion.md): a small CNN shared by the
# exposures, with the confidence measures as its inputs, says where each exposure is right. Its weights
# (mestereo/weights/learned_fusion_sgbm.safetensors) were fitted with SGBM on procedural scenes by
#   mestereo fit_fusion fusion=learned learned.crop=[96,128] learned.objectives=[mixture] learned.methods=[mean]
#     learned.steps=24000 learned.scenes=1536
# and chosen on 96 held-out procedural scenes (bad-2, holes count as bad: confident 0.1589, the 300-step fit
# 0.1406, the 12000-step fit shipped before 0.1343, this 0.1320; docs/fusion.md);
# the JSON beside them holds the command, data and every score.
# backend=sgbm_wls and backend=du2cnn have their own weights: fusion=learned_sgbm_wls, fusion=learned_du2cnn.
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
