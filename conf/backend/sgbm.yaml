# OpenCV semi-global block matching, run on every exposure of the stack (needs the `cv` extra).
# Each key is an argument of mestereo.stereo.sgbm.SGBMStereo; these are its defaults.
_target_: mestereo.stereo.sgbm.SGBMStereo
num_disparities: null      # null: image width / 8, rounded up to a multiple of 16 (96 for the sample)
min_disparity: 0
block_size: 5
p1: null                   # null: 8 * C * block_size^2 (C = 1 grey, 3 colour)
p2: null                   # null: 32 * C * block_size^2
uniqueness_ratio: 10
speckle_window_size: 100
speckle_range: 2
disp12_max_diff: 1         # OpenCV's internal left-right check; <= 0 acts as 1
pre_filter_cap: 63
mode: 3way                 # sgbm | hh | 3way | hh4
color: false               # match grey levels (false) or RGB (true)
pad_border: true           # pad on the left so the leftmost num_disparities columns get matched
wls: false                 # OpenCV's left-right WLS filter (opencv-contrib's cv2.ximgproc): a nearly dense, edge-aware map
wls_lambda: 8000.0         # the filter's regularisation strength
wls_sigma: 1.5             # the filter's colour sensitivity (how sharply image edges stop the smoothing)
holes: null                # background: every hole takes the background of its row (Hirschmueller's fill of
                           #   occlusions, the rule of the guided network's preset); null: holes stay NaN
holes_window: 31           # the rows (odd) over which that background is the median
holes_neighbours: 3        # each side's value: the median of this many nearest matches on the row
