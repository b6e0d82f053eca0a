# Ablation: the paper's weights (fixed.yaml), a plain per-pixel weighted average (one pyramid level).
defaults:
  - fixed
  - _self_

levels: 1
