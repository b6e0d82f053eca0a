# The learned fusion (conf/fusion/learned.yaml) with its weights fitted for the guided network
# (backend=du2cnn_guided, the apps' default backend; mestereo/weights/learned_fusion_du2cnn_guided.safetensors), by
#   mestereo fit_fusion fusion=learned backend=du2cnn_guided learned.name=learned_fusion_du2cnn_guided
# (24 held-out procedural scenes, bad-2: confident 0.1430, this 0.1330). It ties with fusion=learned_sgbm_wls
# for that backend on other held-out scenes, which stays the apps' fusion (docs/fusion.md).
defaults:
  - learned
  - _self_

weights: learned_fusion_du2cnn_guided
