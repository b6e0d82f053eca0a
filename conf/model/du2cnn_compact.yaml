# CPU-sized MEStereo-Du2CNN: narrow ResNet-18 depth clues and two narrow MBConv encoders (unshared),
# multiplied at every resolution, one decoder; the fusion stage comes from the fusion group.
# Beyond the paper (which du2cnn_paper follows): the encoders see the RGB images beside the clues, a
# horizontal correlation at 1/4 and 1/8 joins the product, a coarse disparity read off the 1/4 cost
# volume is what the decoder refines, and disparities are pixels, not width fractions.
# Every architectural choice is a key, so an ablation is a multirun, e.g.
#   mestereo train -m model.du2cnn.encoder.shared_weights=false,true model.du2cnn.encoder_input=clues,rgb
_target_: mestereo.models.mestereo.MEStereoDu2CNN
fusion: ${fusion}
du2cnn:
  _target_: mestereo.models.du2cnn.Du2CNN
  _convert_: all
  encoder_input: rgb_clues      # clues (the paper) | rgb | rgb_clues
  mono_scale: 1.0               # image size the clue network sees, relative to the input
  mono:
    _target_: mestereo.models.mono.MonoDepthClues
    variant: resnet18           # resnet18 | resnet34 | midas_v21
    width: 32                   # stem width of the ResNet (64 = standard ResNet-18)
    features: 16                # width of the MiDaS-style fusion blocks
    head_channels: 8
    non_negative: true
    freeze: false               # true: no gradients, fixed BatchNorm (mono-to-stereo transfer)
    checkpoint: null            # a MonoDepthClues weights file (.pt / .safetensors) of this variant
  encoder:
    shared_weights: false       # true: one siamese encoder (ablation)
    correlation_levels: [1, 2]  # feature maps (0 = 1/2, 1 = 1/4, ...) that also get a cost volume; []: product only
    max_disparity: 96           # largest disparity (input pixels) the correlation scores
    stem_channels: 16
    # one entry per stage; fused = FusedMBConv (dense k x k) where a depthwise MBConv would be memory-bound
    widths: [16, 32, 64, 96, 128]
    depths: [1, 1, 1, 2, 1]
    kernels: [3, 3, 3, 3, 3]
    strides: [1, 2, 2, 2, 2]
    expansions: [1, 2, 2, 4, 4]
    fused: [true, true, true, false, false]
    se_ratio: 0.25
  disparity_scale: 1.0          # pixels per unit of the decoder's output; null: the image width (a fraction of it)
  cost_head:                    # a coarse disparity from the 1/4 correlation (soft arg-max), refined by the decoder
    level: 1
    channels: 32
    layers: 2
  decoder:
    channels: 256               # width at 1/32, halved at every x2 step
    min_channels: 8
    init_disparity: 0.5         # initial disparity, a fraction of disparity_scale (not used with a cost_head)
    upsample_disparity: false   # true: decode features to 1/2, then upsample the disparity map (faster on a CPU)
