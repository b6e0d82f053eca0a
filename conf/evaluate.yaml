# mestereo evaluate: every scene, every exposure and the fused result of a data set vs its ground
# truth (data=sample, the embedded Motorcycle, by default); scenes without ground truth (data=oakd,
# data=folder) by their agreement with SGBM's left-right consistent pixels. With -m (e.g. -m fusion=fixed,no_pyramid)
# every job writes its summary and the collector below writes one comparison table in the sweep folder.
defaults:
  - method
  - override fusion: learned_du2cnn_guided  # the learned fusion fitted for the default backend (docs/fusion.md);
                                            #   fusion=fixed gives the paper's
  - _self_

collect: null  # a sweep folder of an earlier multirun: only collect its jobs into one table

evaluate:
  pictures: true  # colour-mapped PNGs of every scene under scenes/
  limit: null  # evaluate only the first `limit` scenes
  # SGBM (conf/backend/sgbm.yaml) with the evaluated fusion, run beside it: the fused map's help and harm
  # rates against it (skipped when the evaluated backend is that same SGBM), and the agreement score of
  # scenes without ground truth. null: skip it (scenes without ground truth then cannot be scored).
  reference: sgbm

hydra:
  callbacks:
    collect_sweep:
      _target_: mestereo.apps.sweep.CollectSweep
