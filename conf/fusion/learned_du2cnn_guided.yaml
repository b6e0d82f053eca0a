# The learned fusion (conf/fusion/learned.yaml) with its weights fitted for the guided network
# (backend=du2cnn_guided, the apps' default backend; mestereo/weights/learned_fusion_du2cnn_guided.safetensors), by
#   mestereo fit_fusion fusion=learned backend=du2cnn_guided learned.name=learned_fusion_du2cnn_guided
#     learned.crop=[96,128] learned.objectives=[mixture] learned.methods=[mean] learned.steps=12000 learned.scenes=768
# (its 24 held-out procedural scenes, bad-2: confident 0.1524, this 0.1167). The apps' fusion: chosen on held-out
# scenes over fusion=learned_sgbm_wls and fusion=learned (docs/fusion.md).
defaults:
  - learned
  - _self_

weights: learned_fusion_du2cnn_guided
