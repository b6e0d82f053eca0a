"""mestereo: robust depth from multi-exposure stereo images, as differentiable Kornia/PyTorch modules.

The public names load lazily, so ``import mestereo`` stays cheap and optional back-ends
(OpenCV, Hydra) are imported only by the parts that use them.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS: dict[str, str] = {
    # weight measures
    "ContrastWeight": "mestereo.fusion.measures",
    "WellExposedness": "mestereo.fusion.measures",
    "Saturation": "mestereo.fusion.measures",
    "contrast_weight": "mestereo.fusion.measures",
    "well_exposedness": "mestereo.fusion.measures",
    "saturation": "mestereo.fusion.measures",
    "combine_weights": "mestereo.fusion.weights",
    # pyramids
    "GaussianPyramid": "mestereo.fusion.pyramid",
    "LaplacianPyramid": "mestereo.fusion.pyramid",
    "PyramidBlend": "mestereo.fusion.pyramid",
    "gaussian_pyramid": "mestereo.fusion.pyramid",
    "laplacian_pyramid": "mestereo.fusion.pyramid",
    "collapse_laplacian_pyramid": "mestereo.fusion.pyramid",
    "pyramid_blend": "mestereo.fusion.pyramid",
    "pyr_down": "mestereo.fusion.pyramid",
    "pyr_up": "mestereo.fusion.pyramid",
    # fusions
    "DisparityFusion": "mestereo.fusion.disparity_fusion",
    "ExposureFusion": "mestereo.fusion.exposure_fusion",
    "LearnedFusion": "mestereo.fusion.learned",
    # networks
    "MonoDepthClues": "mestereo.models.mono",
    "DualEncoder": "mestereo.models.dual_encoder",
    "Du2CNN": "mestereo.models.du2cnn",
    "MEStereoDu2CNN": "mestereo.models.mestereo",
    # geometry
    "DisparityToDepth": "mestereo.geometry.depth",
    "disparity_to_depth": "mestereo.geometry.depth",
    "disparity_to_points": "mestereo.geometry.pointcloud",
    "write_ply": "mestereo.geometry.pointcloud",
    # stereo backends and metrics
    "SGBMStereo": "mestereo.stereo.sgbm",
    "depth_metrics": "mestereo.metrics.depth",
    "metrics_on_depth": "mestereo.metrics.depth",
    # training
    "DisparityLoss": "mestereo.losses",
    "disparity_loss": "mestereo.losses",
    # pipeline
    "StereoFusionPipeline": "mestereo.pipeline",
}

_SUBPACKAGES = {"fusion", "stereo", "data", "metrics", "geometry", "models", "apps", "pipeline", "config", "hdr"}

__all__ = sorted(_EXPORTS) + sorted(_SUBPACKAGES)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if name in _SUBPACKAGES:
        module = importlib.import_module(f"mestereo.{name}")
        globals()[name] = module
        return module
    raise AttributeError(f"module 'mestereo' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
