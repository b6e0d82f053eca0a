# A method run on stacks (demo, evaluate, infer, fit_fusion): a per-exposure stereo backend, a disparity
# fusion (the pipeline), the image fusion, the data, and the optional test-time adaptation.
defaults:
  - base
  - backend: du2cnn_guided  # the learned network with SGBM's hints, the most accurate on real scenes (README);
                            #   backend=sgbm_wls: OpenCV SGBM + WLS, several times faster on a CPU (docs/speed_network.md)
  - fusion: fixed
  - image_fusion: mertens
  - data: sample
  - _self_

pipeline:
  _target_: mestereo.pipeline.StereoFusionPipeline
  backend: ${backend}
  fusion: ${fusion}

# Test-time adaptation (off by default): before a stack is matched, a copy of a learned backend takes `steps`
# self-supervised Adam steps on it (photometric reconstruction + L1 towards SGBM's consistent pixels).
adapt:
  enabled: false
  steps: 10
  lr: 1.0e-4
  photometric: 1.0   # weight of 0.85 (1 - SSIM) / 2 + 0.15 L1 of the left image from the warped right one
  proxy: 1.0         # weight of the L1 towards SGBM's left-right-checked disparity
