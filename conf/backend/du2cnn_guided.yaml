# The learned backend with hints: the network of conf/model/du2cnn_sharp.yaml (a matching head that keeps
# edges, docs/learned_stereo.md), shipped as mestereo/weights/du2cnn_sharp.safetensors, given OpenCV SGBM's
# left-right-checked disparity as sparse hints (Guided Stereo Matching). Its cost volume covers 0-96 px and
# it runs on the input as it is up to 768 px wide, smaller beyond (max_disparity: auto) or when
# backend.max_disparity=<px> says the disparities go further.
# backend.hints=false runs the same weights without hints; backend.trust_hints=null backend.holes=null shows the
# network's own output.
_target_: mestereo.models.pretrained.pretrained_du2cnn
weights: du2cnn_sharp  # a shipped name (mestereo/weights/<name>.safetensors), a .safetensors file, or a train run folder
scale: null            # resolution the network runs at, relative to the input (null or 1: as it is)
width: null            # instead of scale: the width in pixels it runs at
max_disparity: auto    # the largest disparity the images hold, if above the network's 96 px; auto: the range SGBM
                       #   takes for the width (W / 8 rounded up to 16: 96 px up to 768 px wide), so larger
                       #   captures run smaller
hints: true
trust_hints: 2.0       # where a hint is valid and the network departs from it by more than this (px), take the hint;
                       #   null: the network's own output. Chosen on held-out procedural scenes (docs/learned_stereo.md)
holes: background      # where SGBM left a hole: the farther of the nearest hints left and right on the row; cap: the
                       #   network's output, no nearer than that; null: the network's output. Chosen there too
holes_window: 31       # the rows (odd) over which that background is the median (a stray hint draws no streak);
                       #   chosen there among 1, 9, 31
holes_neighbours: 3    # each side's hint: the median of this many nearest hints on the row (a stray one is
                       #   outvoted); chosen there among 1, 3
right_view: network    # what gives the right views a fusion's left-right check needs: network (the network on the
                       #   mirrored pairs) or sgbm (the hint matcher with the hole rule: the backend in about half the
                       #   time, tied on held-out scenes, bad-3 0.0730 against 0.0726 on the sample; docs/learned_stereo.md)
optimize:                # inference transforms of the loaded network (mestereo.models.inference.optimize_for_inference),
  channels_last: true    #   the disparities the same within float tolerance (docs/speed_network.md)
  fold_batchnorm: false  # BatchNorm is folded into the convolutions on the fly in inference anyway; folding the
                         #   parameters themselves would change what adapt=true fine-tunes
  bf16: false            # bfloat16 autocast (true, or auto: only where the CPU or GPU has native bf16): moves the
                         #   disparities (docs/speed_network.md), so off
