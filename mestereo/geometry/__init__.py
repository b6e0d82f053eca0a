"""Stereo geometry: disparity to depth, disparity to coloured 3D points (PLY), and warping one view into the other."""

from mestereo.geometry.depth import DisparityToDepth, disparity_to_depth
from mestereo.geometry.pointcloud import camera_matrix, disparity_to_points, write_ply
from mestereo.geometry.warp import warp_right_to_left

__all__ = ["DisparityToDepth", "camera_matrix", "disparity_to_depth", "disparity_to_points", "warp_right_to_left",
           "write_ply"]
