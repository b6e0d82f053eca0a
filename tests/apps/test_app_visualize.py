import numpy as np
import torch

from mestereo.evaluation import visualize as vis


def test_colour_map_runs_from_dark_blue_to_dark_red_and_shows_holes_black():
    rgb = vis.colorize(torch.tensor([[[0.0, 5.0, 10.0, float("nan"), 20.0]]]), vmin=0.0, vmax=10.0)
    assert rgb.shape == (1, 5, 3) and rgb.dtype == np.uint8
    assert rgb[0, 0].tolist() == [48, 18, 59]  # (0.19, 0.07, 0.23) * 255, rounded
    assert rgb[0, 2].tolist() == [122, 5, 3]  # (0.48, 0.02, 0.01) * 255
    assert rgb[0, 3].tolist() == [0, 0, 0]
    assert rgb[0, 4].tolist() == rgb[0, 2].tolist()  # clipped above vmax


def test_colour_map_is_ordered_from_blue_to_red():
    rgb = vis.colormap(np.linspace(0, 1, 101))
    hue_side = rgb[:, 0] - rgb[:, 2]  # red minus blue rises across the map
    assert hue_side[0] < 0 < hue_side[-1]
    assert np.all(np.diff(rgb, axis=0) ** 2 < 0.01)  # continuous: no jumps


def test_shared_scale_comes_from_the_first_map_with_values():
    gt = torch.tensor([[[float("nan"), 4.0, 9.0]]])
    assert vis.disparity_range(None, gt, torch.tensor([[[100.0]]])) == (4.0, 9.0)
    assert vis.disparity_range(torch.full((1, 2, 2), float("nan"))) == (0.0, 1.0)


def test_grid_places_labelled_tiles_on_white():
    tile = np.zeros((20, 30, 3), np.uint8)
    picture = vis.grid([[("a", tile), ("b", tile)], [("c", tile), None]], gap=2)
    assert picture.shape == (42, 62, 3)
    assert (picture[22:, 32:] == 255).all()  # the empty cell
    assert picture[30, 10].tolist() == [0, 0, 0]  # inside a tile, below its label


def test_grey_weights_and_shrinking():
    grey = vis.grey(torch.tensor([[[0.0, 0.5, 1.0]]]))
    assert grey[0, :, 0].tolist() == [0, 128, 255] and (grey[..., 0] == grey[..., 2]).all()
    assert vis.shrink(np.full((40, 800, 3), 200, np.uint8), 400).shape == (20, 400, 3)
    # the mean of the pixels whose centres each output covers: 4 columns into 2 (pairs), 3 into 2 (the first
    # output's area [0, 1.5) holds the centres 0.5 and 1.5, the second's [1.5, 3) only 2.5)
    for values, want in (([0, 90, 180, 30], [45, 105]), ([0, 90, 180], [45, 180])):
        row = np.repeat(np.array([values], np.uint8)[..., None], 3, axis=-1).repeat(2, axis=0)
        small = vis.shrink(row, 2)
        assert small.shape == (1, 2, 3) and small[0, :, 0].tolist() == want
