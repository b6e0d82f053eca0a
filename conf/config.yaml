# mestereo's root config: every app (demo, evaluate, infer, train) composes this file.
defaults:
  - backend: sgbm_wls    # OpenCV SGBM + WLS, the most accurate on real scenes (README); backend=du2cnn: the network
  - fusion: fixed
  - model: du2cnn_compact
  - data: sample
  - train: default
  - _self_

seed: 0
device: cpu
overwrite: false  # true: write into a hydra.run.dir that holds another run's results (mestereo.apps.rundir)

hydra:
  callbacks:
    run_folders:  # a folder of its own for every run; no silent overwrite
      _target_: mestereo.apps.rundir.RunFolders

# The method every app runs: a per-exposure stereo backend followed by a disparity fusion.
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

# Mertens fusion of the left images (the HDR image that goes with the fused depth).
image_fusion:
  _target_: mestereo.fusion.exposure_fusion.ExposureFusion
  contrast: 1.0
  saturation: 1.0
  exposure: 1.0
