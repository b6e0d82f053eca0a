# MEStereo-Du2CNN with a matching head that keeps edges (the apps' learned backend):
# one encoder for both views (shared_weights: the correlation compares like with like; false = the
# paper's unshared pair) whose element-wise products feed the decoder, which stops at 1/4 and gives
# the context; a correlation volume at 1/4 over max_disparity pixels read out at its strongest mode,
# local-lookup refinements, convex upsampling to 1/2, a +-2 px warped-feature step there, and a
# convex upsampling to full resolution. With `guidance` the network also takes SGBM's
# left-right-checked disparity as sparse hints (backend=du2cnn_guided); backend=du2cnn runs the same
# weights without them. Every choice is a key, e.g.
#   mestereo train experiment=du2cnn_sharp model.du2cnn.encoder.shared_weights=false
_target_: mestereo.models.mestereo.MEStereoDu2CNN
fusion: ${fusion}
du2cnn:
  _target_: mestereo.models.du2cnn.Du2CNN
  _convert_: all
  encoder_input: rgb            # clues (the paper) | rgb | rgb_clues (then add a mono: block as in du2cnn_compact)
  mono: null
  encoder:
    shared_weights: true
    correlation_levels: []      # the matching head correlates at 1/4 itself
    stem_channels: 16
    widths: [16, 32, 64, 96, 128]
    depths: [1, 1, 1, 2, 1]
    kernels: [3, 3, 3, 3, 3]
    strides: [1, 2, 2, 2, 2]
    expansions: [1, 2, 2, 4, 4]
    fused: [true, true, true, false, false]
    se_ratio: 0.25
  decoder:
    channels: 128               # width at 1/32, halved at every x2 step down to 1/4 (the context width)
    min_channels: 8
  matching:
    max_disparity: 96           # input pixels the cost volume covers (ceil(96 / 4) = 24 candidates at 1/4)
    features: null              # null: match on the encoder's features; {channels: [16, 32], blocks: 1}: an own extractor
    shared_weights: true        # (own extractor only) one for both views
    cost: {channels: 32, layers: 2, readout: mode, radius: 1}   # readout: mode (sharp) | soft (plain soft arg-max)
    refinement: {iterations: 3, radius: 4}                    # lookups of +-radius candidates at 1/4
    fine: {channels: 16, radius: 2}                           # the +-2 px warped-feature step at 1/2
    hint_width: 1.0             # (guided) width of the Gaussian peak at each hint, in 1/4 px
  guidance:                     # null: no hints
    sgbm: {num_disparities: 96} # SGBMStereo options of the hint matcher
    keep: [0.5, 0.8]            # share of the hints kept per training pair
    none: 0.3                   # probability that a training pair gets no hint at all
  hints: true
