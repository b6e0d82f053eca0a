# Ablation: the paper's fusion (fixed.yaml) with contrast switched off: well-exposedness only.
defaults:
  - fixed
  - _self_

contrast: 0.0
