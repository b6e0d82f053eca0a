# mestereo demo: the method (backend per exposure + disparity fusion) on one scene of the data set,
# the embedded sample by default, with pictures and a table against its ground truth. The demo shows the
# confidence-aware fusion; fusion=fixed gives the paper's.
defaults:
  - method
  - override fusion: learned_du2cnn_guided  # the learned fusion fitted for the default backend (docs/fusion.md);
                                            #   fusion=fixed gives the paper's
  - _self_

demo:
  scene: 0  # which item of the data set to show
