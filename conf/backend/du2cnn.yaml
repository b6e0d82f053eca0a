# The learned backend: Du2CNN with the shipped weights (mestereo/weights/du2cnn_compact.safetensors,
# trained by `mestereo train experiment=du2cnn_compact_shipped`). Its disparities are pixels and it
# learned scenes of 2-40 px (backgrounds slanting further), so it runs at two thirds of the input size
# here: the sample's 7-60 px become 5-40 px. For images whose disparities already fit, backend.scale=1.
_target_: mestereo.models.pretrained.pretrained_du2cnn
weights: null          # a .safetensors file from `mestereo train train.export=...`, or a train run folder; null: shipped
scale: 0.67            # resolution the network runs at, relative to the input (1: as it is)
width: null            # instead of scale: the width in pixels it runs at
optimize:                # inference transforms of the loaded network (mestereo.models.inference.optimize_for_inference),
  channels_last: true    #   the disparities the same within float tolerance (docs/speed_network.md)
  fold_batchnorm: false  # BatchNorm is folded into the convolutions on the fly in inference anyway; folding the
                         #   parameters themselves would change what adapt=true fine-tunes
  bf16: false            # bfloat16 autocast (true, or auto: only where the CPU or GPU has native bf16): moves the
                         #   disparities (docs/speed_network.md), so off
