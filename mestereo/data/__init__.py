"""Data in and out: file formats, data set readers, the embedded sample, exposure simulation, procedural scenes.

Every data set yields dicts: ``stereo`` ``(N, 2, 3, H, W)`` float32 in [0, 1], darkest exposure
first; ``disparity`` ``(1, H, W)`` (left view, NaN unknown; absent for the user's own captures);
``calib`` (``baseline``, ``focal``, ``doffs``, ... or ``{}``); ``name``.
"""

from mestereo.data.calib import parse_calib, read_calib, scale_calib
from mestereo.data.conditions import CONDITIONS, condition
from mestereo.data.errors import DataFileError, MissingDataError
from mestereo.data.exposure import (
    SimulateExposures,
    SimulateStereoExposures,
    camera_response,
    noise_std,
    quantize_8bit,
    simulate_exposures,
    simulate_stereo_exposures,
)
from mestereo.data.folder import StereoFolder
from mestereo.data.images import read_disparity_png, read_image
from mestereo.data.lighting import LIGHTINGS, fill_disparity, illumination, stereo_illumination
from mestereo.data.middlebury import Middlebury2005, Middlebury2006, Middlebury2014
from mestereo.data.oakd import OakDPairs
from mestereo.data.pfm import read_disparity_pfm, read_pfm, write_pfm
from mestereo.data.procedural import ProceduralStereo, render_scene
from mestereo.data.sample import MotorcycleSample, motorcycle_calib, sample_motorcycle
from mestereo.data.sceneflow import SceneFlow
from mestereo.data.stack import ExposureSettings

__all__ = [
    "CONDITIONS",
    "LIGHTINGS",
    "DataFileError",
    "ExposureSettings",
    "Middlebury2005",
    "Middlebury2006",
    "Middlebury2014",
    "MissingDataError",
    "MotorcycleSample",
    "OakDPairs",
    "ProceduralStereo",
    "SceneFlow",
    "SimulateExposures",
    "SimulateStereoExposures",
    "StereoFolder",
    "camera_response",
    "condition",
    "fill_disparity",
    "illumination",
    "motorcycle_calib",
    "noise_std",
    "parse_calib",
    "quantize_8bit",
    "read_calib",
    "read_disparity_pfm",
    "read_disparity_png",
    "read_image",
    "read_pfm",
    "render_scene",
    "sample_motorcycle",
    "scale_calib",
    "simulate_exposures",
    "simulate_stereo_exposures",
    "stereo_illumination",
    "write_pfm",
]
