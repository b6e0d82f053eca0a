# The paper's fusion (fixed.yaml) with learnable exponents and sigma (kept positive by exp).
defaults:
  - fixed
  - _self_

learnable: true
