# The learned fusion (conf/fusion/learned.yaml) with its weights fitted for SGBM + WLS (backend=sgbm_wls, the apps'
# default backend before the guided network) (mestereo/weights/learned_fusion_sgbm_wls.safetensors), by
#   mestereo fit_fusion fusion=learned backend=sgbm_wls learned.name=learned_fusion_sgbm_wls
# (24 held-out procedural scenes, bad-2: confident 0.1585, this 0.1240)
defaults:
  - learned
  - _self_

weights: learned_fusion_sgbm_wls
