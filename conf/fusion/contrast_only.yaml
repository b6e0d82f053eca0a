# Ablation: the paper's fusion (fixed.yaml) with well-exposedness switched off: contrast only.
defaults:
  - fixed
  - _self_

exposure: 0.0
