# The Middlebury 2014 Motorcycle pair shipped with scikit-image (741x500, ground truth, calibration),
# lit by a 6-stop ramp and exposed at EV -2, 0, +2: every single exposure loses detail somewhere.
# The capture is data.dataset.exposure (conf/data/exposure/bracket.yaml); a named condition
# (mestereo.data.conditions) replaces evs/lighting/stops/response:
#   data.dataset.exposure.condition=spot7_filmic_ev2
defaults:
  - exposure@dataset.exposure: bracket
  - _self_

name: sample
dataset:
  _target_: mestereo.data.sample.MotorcycleSample
  seed: ${seed}
  exposure:
    lighting: ramp
