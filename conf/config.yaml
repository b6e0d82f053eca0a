# mestereo's root config: every app (demo, evaluate, infer, train) composes this file.
defaults:
  - backend: du2cnn      # the shipped network; backend=sgbm: OpenCV's semi-global matching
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

# Mertens fusion of the left images (the HDR image that goes with the fused depth).
image_fusion:
  _target_: mestereo.fusion.exposure_fusion.ExposureFusion
  contrast: 1.0
  saturation: 1.0
  exposure: 1.0
