# MEStereo-Du2CNN as in the paper (section III-A): MiDaS v2.1 depth clues (ResNeXt-101 32x8d, frozen:
# the mono-to-stereo transfer learning) into two unshared EfficientNet-B0 encoders whose features are
# multiplied at every resolution, one bilinear decoder; the fusion stage comes from the fusion group.
# Load the official clues with model.du2cnn.mono.checkpoint=<dir>/midas_v21_384.pt
_target_: mestereo.models.mestereo.MEStereoDu2CNN
fusion: ${fusion}
du2cnn:
  _target_: mestereo.models.du2cnn.Du2CNN
  _convert_: all
  encoder_input: clues          # clues (the paper) | rgb | rgb_clues
  mono_scale: 1.0
  mono:
    _target_: mestereo.models.mono.MonoDepthClues
    variant: midas_v21
    width: 64
    features: 256
    head_channels: 32
    non_negative: true
    freeze: true
    checkpoint: null            # midas_v21_384.pt (or .safetensors); null = random weights
  encoder:
    shared_weights: false
    correlation_levels: []      # the paper: the product only (du2cnn_compact adds a cost volume)
    max_disparity: 96
    stem_channels: 32
    # EfficientNet-B0 stages 2-8
    widths: [16, 24, 40, 80, 112, 192, 320]
    depths: [1, 2, 2, 3, 3, 4, 1]
    kernels: [3, 3, 5, 3, 5, 5, 3]
    strides: [1, 2, 2, 2, 1, 2, 1]
    expansions: [1, 6, 6, 6, 6, 6, 6]
    fused: [false, false, false, false, false, false, false]
    se_ratio: 0.25
  disparity_scale: null         # the decoder's output is a fraction of the image width
  cost_head: null               # the paper regresses the disparity in the decoder alone
  decoder:
    channels: 256
    min_channels: 8
    init_disparity: 0.05
    upsample_disparity: false   # decode features up to the input resolution
