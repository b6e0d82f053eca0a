"""Procedural scenes: exact ground truth (warping reproduces the left view), occlusions, HDR, the data set,
thin structures, textureless and repetitive layers, the right camera's margin."""

import math

import pytest
import torch
import torch.nn.functional as F

from mestereo.data import ProceduralStereo, render_scene
from mestereo.data.procedural import THIN_KINDS, _draw_layers, _render_layers


def warp_right_by(scene, shift=0.0):
    """Left-view reconstruction from the right radiance at x - d (bilinear grid_sample) and the pixels to compare.

    Compared: known disparity, and both right pixels the sample interpolates show the left pixel's layer
    (so interpolation never mixes surfaces across a depth edge).
    """
    radiance, disparity, labels = scene["radiance"], scene["disparity"][0], scene["labels"][:, 0]
    height, width = disparity.shape
    y, x = torch.meshgrid(torch.arange(height, dtype=torch.float32), torch.arange(width, dtype=torch.float32),
                          indexing="ij")
    xs = x - torch.nan_to_num(disparity) - shift
    grid = torch.stack([xs / (width - 1) * 2 - 1, y / (height - 1) * 2 - 1], dim=-1)[None]
    warped = F.grid_sample(radiance[1:], grid, mode="bilinear", align_corners=True)[0]
    lo = xs.floor().clamp(0, width - 1).long()
    hi = (lo + 1).clamp(max=width - 1)
    same = (labels[1].gather(1, lo) == labels[0]) & (labels[1].gather(1, hi) == labels[0])
    return warped, ~disparity.isnan() & same & (xs >= 0)


def layer_normalised_error(scene, warped, mask):
    """Largest and mean |warped - left| on ``mask``, each pixel relative to the brightest radiance of its layer."""
    left, labels = scene["radiance"][0], scene["labels"][0, 0]
    error = (warped - left).abs().amax(0)
    worst, total = 0.0, []
    for k in labels[mask].unique():
        pixels = mask & (labels == k)
        relative = error[pixels] / left[:, pixels].amax()
        worst, total = max(worst, relative.max().item()), total + [relative]
    return worst, torch.cat(total).mean().item()


@pytest.mark.parametrize("seed, background_slant", [(s, 0.1) for s in range(6)] + [(s, 1.0) for s in range(3)])
def test_warping_the_right_view_reproduces_the_left(seed, background_slant):
    # magnified textures: bilinear interpolation is then nearly exact, so the tolerance is tight
    scene = render_scene(seed, 64, 96, texture_scale=(0.02, 0.04), background_slant=background_slant)
    warped, mask = warp_right_by(scene)
    assert mask.float().mean() > 0.6
    worst, mean = layer_normalised_error(scene, warped, mask)
    assert worst < 0.01 and mean < 2e-4


def test_default_textures_pin_the_disparity_to_a_fraction_of_a_pixel():
    errors, shifted = [], []
    for seed in range(4):
        scene = render_scene(100 + seed, 64, 96)
        warped, mask = warp_right_by(scene)
        errors.append(layer_normalised_error(scene, warped, mask)[1])
        for shift in (-0.5, 0.5):
            warped, mask_shifted = warp_right_by(scene, shift)
            shifted.append(layer_normalised_error(scene, warped, mask & mask_shifted)[1])
    assert max(errors) < 0.015
    assert min(shifted) > 3 * max(errors)  # half a pixel off is clearly worse: the ground truth is sharp


def test_occluded_pixels_are_nan_and_do_not_match():
    scene = render_scene(7, 64, 96, layers=(4, 5))
    disparity, surface = scene["disparity"][0], scene["surface_disparity"][0]
    occluded = disparity.isnan()
    assert 0.01 < occluded.float().mean() < 0.5
    assert torch.equal(disparity[~occluded], surface[~occluded])
    # at their own surface's disparity, occluded pixels inside the right image see another surface there
    x = torch.arange(disparity.shape[1]).expand_as(disparity)
    warped, _ = warp_right_by({**scene, "disparity": surface[None]})
    _, valid = warp_right_by(scene)
    hidden = occluded & (x - surface >= 0)
    assert hidden.sum() > 20
    error = (warped - scene["radiance"][0]).abs().amax(0) / scene["radiance"][0].amax(0).clamp_min(1e-6)
    assert error[hidden].median() > 10 * error[valid].median()


def test_disparity_range_and_slanted_planes():
    scene = render_scene(3, 64, 96, min_disparity=4.0, max_disparity=20.0)
    known = scene["disparity"][~scene["disparity"].isnan()]
    assert known.min() >= 4.0 - 1e-3 and known.max() <= 20.0 + 1e-3
    slanted = 0
    for seed in range(10):
        scene = render_scene(seed, 48, 64)
        d, labels = scene["disparity"][0], scene["labels"][0, 0]
        for k in labels.unique():
            values = d[(labels == k) & ~d.isnan()]
            slanted += int(values.numel() > 10 and values.max() - values.min() > 0.5)
    assert slanted >= 5  # fronto-parallel and slanted layers both occur


def test_background_slant_spreads_the_background_and_keeps_it_in_range():
    def background_spread(slant):
        spreads = []
        for seed in range(12):
            scene = render_scene(seed, 48, 64, min_disparity=2.0, max_disparity=40.0, background_slant=slant,
                                 layers=(0, 0))  # the background alone: its plane is the whole image
            d = scene["surface_disparity"][0]
            assert d.min() >= 2.0 - 1e-4
            assert d.max() <= 2.0 + max(0.2 + slant, 2 * slant) * 38 + 1e-3  # the documented upper bound
            spreads.append(float(d.max() - d.min()))
        return max(spreads)

    # 0.1 of the 38 px range along each axis at most; 1.0 lets a plane change by tens of pixels, like a floor
    assert background_spread(0.1) <= 0.2 * 38 + 1e-3
    assert background_spread(1.0) > 0.5 * 38


def test_radiance_is_hdr_and_no_exposure_holds_the_whole_scene():
    spans = []
    for index in range(6):
        luminance = render_scene(index, 48, 64, stops=8.0)["radiance"][0].mean(0).flatten()
        low, high = torch.quantile(luminance, torch.tensor([0.02, 0.98]))
        spans.append(torch.log2(high / low).item())
    assert min(spans) > 4 and sorted(spans)[len(spans) // 2] > 6  # stops between the 2% and 98% radiance
    dataset = ProceduralStereo(length=10, height=48, width=64, exposure={"evs": (-2.0, 0.0, 2.0)}, stops=8.0)
    dark, bright = torch.zeros(len(dataset), 3), torch.zeros(len(dataset), 3)
    for index in range(len(dataset)):
        left = dataset[index]["stereo"][:, 0]
        dark[index] = (left.amax(1) <= 10 / 255).float().mean(dim=(1, 2))
        bright[index] = (left.amin(1) >= 250 / 255).float().mean(dim=(1, 2))
    loses = (dark > 0.005) | (bright > 0.005)
    assert (loses.float().mean(0) >= 0.8).all()  # each exposure loses shadows or highlights in most scenes
    assert (dark.mean(0).diff() < 0).all() and (bright.mean(0).diff() > 0).all()


def test_dataset_items_are_deterministic_and_of_the_standard_form():
    dataset = ProceduralStereo(length=3, height=32, width=48, exposure={"evs": (-1.0, 1.0)}, seed=10)
    item = dataset[1]
    assert set(item) == {"stereo", "disparity", "calib", "name", "evs"} and item["name"] == "procedural-000011"
    assert item["evs"] == [-1.0, 1.0]
    assert item["stereo"].shape == (2, 2, 3, 32, 48) and item["disparity"].shape == (1, 32, 48)
    assert item["stereo"].min() >= 0 and item["stereo"].max() <= 1
    assert torch.equal(item["stereo"], dataset[1]["stereo"]) and not torch.equal(item["stereo"], dataset[2]["stereo"])
    assert torch.equal(dataset[-1]["stereo"], dataset[2]["stereo"])
    assert {"focal", "baseline", "doffs"} <= set(item["calib"])
    with pytest.raises(IndexError):
        dataset[3]
    single = ProceduralStereo(length=1, height=16, width=24, exposure={"evs": None})[0]
    assert single["stereo"].shape == (1, 2, 3, 16, 24)
    batch = torch.utils.data.default_collate([dataset[0], dataset[1]])
    assert batch["stereo"].shape == (2, 2, 2, 3, 32, 48) and batch["calib"]["focal"].shape == (2,)


def test_bad_options():
    with pytest.raises(ValueError, match="min_disparity < max_disparity"):
        render_scene(0, 16, 16, min_disparity=5.0, max_disparity=2.0)
    with pytest.raises(ValueError, match="layers"):
        render_scene(0, 16, 16, layers=(3, 1))
    with pytest.raises(ValueError, match="background_slant"):
        render_scene(0, 16, 16, background_slant=-0.5)
    with pytest.raises(ValueError, match="length"):
        ProceduralStereo(length=0)


# --- harder content: thin structures, textureless and repetitive layers, the right camera's margin

HARD = {"thin_structures": 1.0, "textureless": 0.3, "repetitive": 0.3}


def near_an_edge(labels: torch.Tensor, k: int) -> torch.Tensor:
    """Pixels of label ``k`` with a pixel of another label within 2 px (5x5 window): ``(H, W)`` bool."""
    other = (labels != k).float()[None, None]
    return (F.max_pool2d(other, 5, stride=1, padding=2)[0, 0] > 0) & (labels == k)


def edge_share(scene) -> list[float]:
    """For each foreground layer visible on 40+ left pixels, the share of them that lie near an edge."""
    labels = scene["labels"][0, 0]
    return [near_an_edge(labels, k).sum().item() / (labels == k).sum().item()
            for k in labels.unique().tolist() if k > 0 and (labels == k).sum() >= 40]


def test_new_keys_off_are_the_plain_scenes():
    off = {"thin_structures": 0.0, "textureless": 0.0, "repetitive": 0.0, "margin": 0.0}
    for seed in range(3):
        plain, explicit = render_scene(seed, 40, 56), render_scene(seed, 40, 56, **off)
        for key in plain:
            assert torch.equal(plain[key].nan_to_num(-1.0), explicit[key].nan_to_num(-1.0)), key
    item, explicit = ProceduralStereo(length=1, height=32, width=48)[0], ProceduralStereo(1, 32, 48, **off)[0]
    assert torch.equal(item["stereo"], explicit["stereo"])
    # the harder content is drawn after the layers: the background plane (where it is seen) stays the same
    plain, hard = render_scene(5, 48, 64), render_scene(5, 48, 64, **HARD)
    both = (plain["labels"][0, 0] == 0) & (hard["labels"][0, 0] == 0)
    assert both.sum() > 100
    assert torch.equal(plain["surface_disparity"][0][both], hard["surface_disparity"][0][both])


@pytest.mark.parametrize("kind", THIN_KINDS)
def test_thin_structures_are_thin(kind):
    shares = []
    for seed in range(4):
        shares += edge_share(render_scene(seed, 96, 128, thin_structures=1.0, thin_kinds=(kind,)))
    solid = [s for seed in range(4) for s in edge_share(render_scene(seed, 96, 128))]
    assert len(shares) >= 4
    # thin parts (1-4 px wide): most of a thin layer's pixels lie within 2 px of something else
    assert sorted(shares)[len(shares) // 2] > 0.75 > 0.45 > sorted(solid)[len(solid) // 2]


def integer_fronto_parallel(seed: int, height: int, width: int, **options):
    """The layers of a scene with integer, fronto-parallel planes: matches fall exactly on pixel centres."""
    scene = _draw_layers(seed, height, width, **options)
    scene.a, scene.b, scene.c = scene.a.round(), torch.zeros_like(scene.b), torch.zeros_like(scene.c)
    return scene


@pytest.mark.parametrize("seed", range(4))
def test_thin_layers_match_pixel_for_pixel_and_occlusions_are_exact(seed):
    height, width = 64, 96
    layers = integer_fronto_parallel(seed, height, width, layers=(3, 5), **HARD)
    scene = _render_layers(layers, height, width)
    d, labels, radiance = scene["disparity"][0], scene["labels"][:, 0], scene["radiance"]
    surface = scene["surface_disparity"][0]
    x = torch.arange(width).expand(height, width)
    xr = x - surface.long()
    inside = xr >= 0
    rows = torch.arange(height).view(-1, 1).expand(height, width)
    seen = inside.clone()
    seen[inside] = labels[1][rows[inside], xr[inside]] == labels[0][inside]
    assert torch.equal(~d.isnan(), seen)  # NaN exactly where the right view shows another layer or nothing
    assert (labels[0] > 0).sum() > 200 and (~seen & inside).sum() > 20
    # where seen, the right view at x - d is the left view, bit for bit, and d is its layer's plane alone
    assert torch.equal(radiance[0][:, seen], radiance[1][:, rows[seen], xr[seen]])
    assert torch.equal(surface, layers.a.float()[labels[0]])


@pytest.mark.parametrize("seed", range(3))
def test_the_margin_is_a_wider_right_camera(seed):
    height, width, margin = 48, 64, 24
    layers = integer_fronto_parallel(seed, height, width, layers=(3, 5), max_disparity=20.0, **HARD)
    narrow = _render_layers(layers, height, width, margin=math.inf)["disparity"][0]
    # the same scene moved right by the margin and rendered wider: its right camera sees the margin for real
    layers.cx = layers.cx + margin
    wide = _render_layers(layers, height, width + margin)["disparity"][0, :, margin:]
    assert torch.equal(narrow.isnan(), wide.isnan()) and torch.equal(narrow[~narrow.isnan()], wide[~wide.isnan()])
    border = torch.arange(width).expand(height, width) < 20
    assert narrow[border].isfinite().float().mean() > 0.5  # the plain scene has no match there at all
    assert _render_layers(layers, height, width + margin)["disparity"][0, :, :4].isnan().all()


@pytest.mark.parametrize("seed", range(4))
def test_slanted_thin_scenes_warp_exactly_and_their_ground_truth_is_planar(seed):
    # magnified textures, no square-wave patterns: bilinear interpolation is then nearly exact (the
    # patterns are exact too: test_thin_layers_match_pixel_for_pixel_and_occlusions_are_exact)
    scene = render_scene(seed, 64, 96, texture_scale=(0.02, 0.04), background_slant=0.5, thin_structures=1.0,
                         textureless=0.3)
    warped, mask = warp_right_by(scene)
    assert mask.float().mean() > 0.4
    worst, mean = layer_normalised_error(scene, warped, mask)
    assert worst < 0.01 and mean < 2e-4
    # the ground truth of each layer is one plane a + b x + c y: no blend at edges, even on 1 px wires
    d, labels = scene["surface_disparity"][0].double(), scene["labels"][0, 0]
    y, x = torch.meshgrid(torch.arange(64.0, dtype=torch.float64), torch.arange(96.0, dtype=torch.float64),
                          indexing="ij")
    for k in labels.unique():
        pixels = labels == k
        design = torch.stack([torch.ones_like(x[pixels]), x[pixels], y[pixels]], dim=1)
        plane = torch.linalg.lstsq(design, d[pixels, None]).solution
        assert (design @ plane - d[pixels, None]).abs().max() < 1e-4


def test_layer_edges_are_crisp_and_textureless_layers_are_flat():
    """Flat layers vary by well under 0.2 stop between neighbours; an edge pixel matches its own layer's
    neighbour, never a mix with the other layer (their gains differ by up to 8 stops)."""
    for seed in range(3):
        scene = render_scene(seed, 64, 96, thin_structures=0.5, textureless=1.0)
        log, labels = scene["radiance"][0].mean(0).log2(), scene["labels"][0, 0]
        same = labels[:, 1:] == labels[:, :-1]
        step = (log[:, 1:] - log[:, :-1]).abs()
        edge = ~same
        assert edge.sum() > 50 and step[same].max() < 0.2
        # an edge pixel and the pixel beyond it (same layer as the edge pixel) agree as well as inner ones do
        inner = same[:, 1:] & edge[:, :-1]  # x+1 starts a layer that goes on at x+2
        assert (log[:, 2:] - log[:, 1:-1]).abs()[inner].max() < 0.2
        assert step[edge].max() > 1.0  # the edges themselves are real jumps


def test_repetitive_layers_have_two_levels():
    jumps, total = 0, 0
    for seed in range(3):
        scene = render_scene(seed, 64, 96, repetitive=1.0)
        log, labels = scene["radiance"][0].mean(0).log2(), scene["labels"][0, 0]
        same = labels[:, 1:] == labels[:, :-1]
        step = (log[:, 1:] - log[:, :-1]).abs()[same]
        assert ((step < 0.05) | (step > 1.0)).all()  # the shading between levels; contrast 0.4-0.9 across them
        jumps, total = jumps + (step > 1.0).sum().item(), total + step.numel()
    assert jumps > 0.05 * total  # periods of 3-16 px


def test_wide_rendering_items_lose_no_match_to_the_border():
    dataset = ProceduralStereo(length=3, height=48, width=64, exposure={"evs": (0.0,)}, margin=math.inf,
                               max_disparity=30.0, **HARD)
    for index in range(3):
        item = dataset[index]
        scene = render_scene(index, 48, 64, margin=math.inf, max_disparity=30.0, **HARD)
        assert torch.equal(item["disparity"].nan_to_num(-1.0), scene["disparity"].nan_to_num(-1.0))
    plain = render_scene(0, 48, 64, max_disparity=30.0)["disparity"][0]
    wide = render_scene(0, 48, 64, max_disparity=30.0, margin=math.inf)["disparity"][0]
    assert plain[:, :2].isnan().all() and wide[:, :2].isfinite().float().mean() > 0.5


def test_large_disparities_at_training_size():
    scene = render_scene(1, 128, 192, min_disparity=0.0, max_disparity=96.0, margin=math.inf, **HARD)
    known = scene["disparity"][~scene["disparity"].isnan()]
    assert known.min() >= 0 and known.max() > 60 and known.max() <= 96.0 + 1e-3
    warped, mask = warp_right_by(render_scene(1, 64, 96, min_disparity=0.0, max_disparity=60.0,
                                              texture_scale=(0.02, 0.04), margin=math.inf, **HARD))
    assert mask.float().mean() > 0.2


def test_bad_content_options_are_named():
    for key in ("thin_structures", "textureless", "repetitive"):
        with pytest.raises(ValueError, match=key):
            render_scene(0, 16, 16, **{key: 1.5})
    with pytest.raises(ValueError, match="textureless \\+ repetitive"):
        render_scene(0, 16, 16, textureless=0.6, repetitive=0.6)
    with pytest.raises(ValueError, match="thin_kinds"):
        render_scene(0, 16, 16, thin_structures=0.5, thin_kinds=("ropes",))
    with pytest.raises(ValueError, match="margin"):
        render_scene(0, 16, 16, margin=-1.0)


def test_the_hard_config_composes_on_the_plain_one():
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    from mestereo.config import config_dir

    with initialize_config_dir(config_dir=str(config_dir()), version_base=None):
        hard = compose("train_app", overrides=["data=procedural_hard", "data.dataset.length=2",
                                               "data.dataset.height=32", "data.dataset.width=48"])
        plain = compose("train_app", overrides=["data=procedural"])
    assert hard.data.name == "procedural_hard" and plain.data.dataset.thin_structures == 0
    assert hard.data.dataset.margin == math.inf and hard.data.dataset.thin_structures > 0
    assert set(hard.data.dataset) == set(plain.data.dataset)  # composed, not copied: the same keys
    item = instantiate(hard.data.dataset)[1]
    assert item["stereo"].shape == (3, 2, 3, 32, 48) and item["disparity"][..., 0].isfinite().any()
