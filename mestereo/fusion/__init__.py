"""The fusion stage: weight measures, pyramids, disparity fusion (fixed, confidence-aware and learned)
and Mertens exposure fusion."""
