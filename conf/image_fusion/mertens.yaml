# Mertens exposure fusion of the left images (the fused picture beside the fused depth); = OpenCV's MergeMertens.
_target_: mestereo.fusion.exposure_fusion.ExposureFusion
contrast: 1.0
saturation: 1.0
exposure: 1.0
