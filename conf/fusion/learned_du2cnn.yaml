# The learned fusion (conf/fusion/learned.yaml) with its weights fitted for the learned backend
# (backend=du2cnn, the shipped compact network; mestereo/weights/learned_fusion_du2cnn.safetensors), by
#   mestereo fit_fusion fusion=learned backend=du2cnn learned.name=learned_fusion_du2cnn
# (24 held-out procedural scenes, bad-2: confident 0.4212, this 0.4047)
defaults:
  - learned
  - _self_

weights: learned_fusion_du2cnn
