# mestereo infer: your own multi-exposure stereo images -> fused disparity, per-exposure disparities
# and weights, the Mertens-fused left image, the left view's radiance map (with exposure times: EXIF,
# exposures.txt), and with a calibration depth and a coloured point cloud.
# Input: data.root=<folder> (layout: mestereo.data.folder), or explicit lists:
#   data.root=null data.dataset.left=[a.png,b.png] data.dataset.right=[c.png,d.png] data.dataset.calib=calib.txt
defaults:
  - method
  - hdr: debevec  # the left view's radiance map (fused_radiance.hdr/.exr/.png); hdr=robertson merges with Robertson's
  - override fusion: learned_du2cnn_guided  # the learned fusion fitted for the default backend (docs/fusion.md);
                                            #   fusion=fixed gives the paper's
  - override data: folder
  - _self_

infer:
  ply_hdr_colors: false  # also store the radiance of each point in the PLY (float hdr_red, hdr_green, hdr_blue)
  # the point cloud keeps the pixels whose fused_confidence (the fusion's estimate that the pixel is right,
  # 0 where no exposure matched and the fill made the value) is at least this; 0 keeps every pixel
  min_confidence: 0.5
  # a pixel whose parallax (disparity + doffs) is below this many px has no measurable depth (SGBM resolves 1/16
  # px): depth.pfm holds it as unknown (inf) and the point cloud leaves it out, not 1e20 baselines away
  min_disparity: 0.0625
  # Larger images are refused with their estimated peak memory (mestereo.apps.tiling), or with tile=true run
  # through the backend in windows of at most this size: SGBM in full-width strips, others in tiles
  max_megapixels: 8.0    # null: no limit
  tile: false
  tile_overlap: 160      # px a network's tile reaches past its core: >= the largest disparity (the shipped one: 143 px)
