"""HDR radiance from exposure brackets: camera-response recovery, radiance merges, tone mapping, HDR files.

The HDR half of 3D HDR content (the depth is the other): ``calibrate_debevec`` recovers the camera
response, ``merge_debevec`` / ``HDRMerge`` merge the bracket into linear radiance (equal to
OpenCV's), ``tonemap_reinhard`` makes a preview, ``write_hdr`` / ``read_hdr`` store Radiance RGBE
files and ``write_exr`` / ``read_exr`` OpenEXR ones (with the ``hdr`` extra).
"""

from mestereo.hdr.calibrate import calibrate_debevec, sample_grid
from mestereo.hdr.exr import have_openexr, read_exr, write_exr
from mestereo.hdr.item import radiance_from_item, radiance_map, save_radiance
from mestereo.hdr.levels import hat_weights, linear_response, lookup, robertson_weights
from mestereo.hdr.merge import HDRMerge, default_response, merge_debevec, merge_robertson, monotone_log_response
from mestereo.hdr.rgbe import HDRFileError, float_to_rgbe, read_hdr, rgbe_to_float, write_hdr
from mestereo.hdr.times import capture_times, exif_exposure, item_times, read_times_file, times_from_evs
from mestereo.hdr.tonemap import ReinhardTonemap, luminance, tonemap_reinhard

__all__ = [
    "HDRFileError",
    "HDRMerge",
    "ReinhardTonemap",
    "calibrate_debevec",
    "capture_times",
    "default_response",
    "exif_exposure",
    "float_to_rgbe",
    "hat_weights",
    "have_openexr",
    "item_times",
    "linear_response",
    "lookup",
    "luminance",
    "merge_debevec",
    "merge_robertson",
    "monotone_log_response",
    "radiance_from_item",
    "radiance_map",
    "read_exr",
    "read_hdr",
    "read_times_file",
    "rgbe_to_float",
    "robertson_weights",
    "sample_grid",
    "save_radiance",
    "times_from_evs",
    "tonemap_reinhard",
    "write_exr",
    "write_hdr",
]
