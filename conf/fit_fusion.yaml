# mestereo fit_fusion: fit the exponents of a learnable disparity fusion on procedural scenes under many
# lighting conditions (never on the evaluation sample), with the configured backend, and write the
# result as a fusion preset (conf/fusion/confident.yaml was made this way).
defaults:
  - method
  - override backend: sgbm  # conf/fusion/confident.yaml was fitted on SGBM; backend=du2cnn fits the network's
  - override data: procedural  # the scenes (data.dataset.* options apply; the fit: keys set size, seeds, lighting)
  - _self_

fit:
  scenes: 24             # training scenes
  validation: 16         # held-out scenes that choose between the level options
  height: 160
  width: 224
  seed: 1000             # first scene's seed (validation scenes follow)
  lightings: [ramp, diagonal, spot, two_spots, window, vignette, uniform]
  lighting_stops: [5.0, 8.0]
  responses: [srgb, gamma, filmic]
  ev_spacings: [1.0, 1.5, 2.0, 3.0]
  exposures: [3, 3, 3, 5]   # exposures per scene (each >= 2), cycled through the scenes
  steps: 80
  lr: 0.08
  threshold: 2.0         # the bad-k the objective approximates
  temperature: 0.3
  levels: [1, null]      # pyramid options tried; the best on the validation scenes is kept
  methods: [pyramid, median]   # and the per-pixel weighted median in place of the blend (with the levels=1 fit:
                               # median needs a 1 in levels)
  init:                  # starting values of the exponents
    contrast: 0.5
    exposure: 1.0
    consistency: 1.0
    snr: 1.0
    confidence: 1.0
  preset_path: null      # also write the preset here, in a folder that exists (e.g. conf/fusion/confident.yaml)

# fusion=learned: fit the network of mestereo.fusion.learned.LearnedFusion instead (conf/fusion/learned.yaml
# was made this way); the scenes' size, seeds and lightings are the fit: keys above.
learned:
  scenes: 64             # training scenes
  validation: 24         # held-out scenes that choose between the objectives and blends
  exposures: [2, 3, 4, 5]
  steps: 150
  batch: 8               # scenes per step
  crop: [64, 96]         # a random window of each (null: whole scenes)
  lr: 5.0e-3
  temperature: 0.5
  epe_weight: 0.05
  objectives: [mixture, oracle_ce]    # each fitted from the same start; the best on the held-out scenes is kept
  methods: [median, mean]
  init: null             # start the network from these weights (a shipped name or a file; steps=0: keep them)
  residual_steps: 0       # > 0: then fit the optional residual on the chosen network (whole scenes), kept if it wins
  name: learned_fusion_sgbm   # file name of the weights (<name>.safetensors and <name>.json)
  weights_path: null     # also copy the weights (and their JSON) here, e.g. mestereo/weights/learned_fusion_sgbm.safetensors
