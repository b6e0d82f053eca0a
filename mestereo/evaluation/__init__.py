"""Running a method over scenes and scoring it: one scene through a pipeline (:mod:`.scene`), its scores
against ground truth with the per-pixel oracle and the share of its gain (:mod:`.scoring`), result tables
(:mod:`.tables`), pictures (:mod:`.visualize`), checks before a run (:mod:`.preflight`), test-time
adaptation (:mod:`.adapt`) and the radiance maps' quality (:mod:`.radiance`).

The apps (:mod:`mestereo.apps`) call these; training uses them for its final evaluation.
"""
