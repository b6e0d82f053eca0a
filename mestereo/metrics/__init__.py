"""Evaluation metrics: the paper's depth metrics and the stereo field's disparity metrics."""

from mestereo.metrics.agreement import agreement_rate, lr_consistent
from mestereo.metrics.bad_pixels import bad_pixel_rate
from mestereo.metrics.depth import (
    DEPTH_KEYS,
    SPACES,
    STEREO_KEYS,
    cap_to_farthest,
    depth_metrics,
    farthest_disparity,
    metrics_on_depth,
)
from mestereo.metrics.edges import EDGE_KEYS, depth_edges, edge_band, edge_band_metrics
from mestereo.metrics.reference import HELP_HARM_KEYS, help_harm
from mestereo.metrics.ssim import masked_ssim

__all__ = [
    "DEPTH_KEYS",
    "EDGE_KEYS",
    "HELP_HARM_KEYS",
    "SPACES",
    "STEREO_KEYS",
    "agreement_rate",
    "bad_pixel_rate",
    "cap_to_farthest",
    "depth_edges",
    "depth_metrics",
    "edge_band",
    "edge_band_metrics",
    "farthest_disparity",
    "help_harm",
    "lr_consistent",
    "masked_ssim",
    "metrics_on_depth",
]
