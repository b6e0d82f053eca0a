"""Procedural stereo scenes with exact ground-truth disparity, for training on a CPU and for tests.

A scene is a background plane and a few foreground layers, each a planar surface (fronto-parallel
or slanted) whose disparity in the left view is ``d(x, y) = a + b x + c y`` and whose outline is a
rotated super-ellipse (ellipses to rounded rectangles). Surfaces carry textures from
scikit-image's sample images (photographs and material textures, tinted) or fractal noise, attached
to the surface: the texture coordinate of a surface point is its left-image position. The right
view sees the surface point at ``x_right = x_left - d``; for a plane this inverts in closed form,
``x_left = (x_right + a + c y) / (1 - b)``, so both views are rendered exactly, with a z-buffer
on disparity (nearer = larger disparity wins).

Radiance is HDR and linear: each layer's albedo (mean 0.25) is scaled by its own gain; the gains
span ``stops`` stops, one layer at each end, so that no single exposure holds the whole scene (with
8 stops and EVs -2, 0, +2, the dark exposure crushes or drowns in noise the dark layers and the
bright one clips the bright layers), with a gentle shading gradient (up to one stop) across each
surface.
Left pixels whose scene point the right camera cannot see (hidden by a nearer layer, or outside
the right image) get a NaN disparity.

Options (all off by default, and then the scenes are exactly the plain ones): a share of the foreground
layers becomes a *thin structure* (:data:`THIN_KINDS`: 1-4 px bars and wires at random angles, a wire
mesh, a perforated plate, a spoked wheel), a share of the layers gets a flat albedo (textureless) or
a periodic one (stripes, a grid). A thin structure is still one plane with an outline defined on the
surface (its ``inside`` mask is a function of the surface point), so the closed-form inversion, the
z-buffer and the occlusion test stay exact in both views. Every pixel is point-sampled at its
centre: the ground truth is one plane's value (never a blend) and the radiance at a layer's edge is
that layer's or the other's, never a mix. ``margin`` lets the right camera see that many pixels
left of its image (rendered wider), so that left pixels near the left border keep their match.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from functools import lru_cache

import kornia
import torch
import torch.nn.functional as F
from skimage import data
from torch.utils.data import Dataset

from mestereo.data.stack import ExposureSettings, exposure_settings

TEXTURE_SIZE = 256
PHOTO_TEXTURES = ("astronaut", "coffee", "chelsea", "rocket", "immunohistochemistry", "colorwheel")
GREY_TEXTURES = ("brick", "grass", "gravel", "camera", "moon", "text", "page", "coins", "clock")
NOISE_TEXTURES = 4
ALBEDO = 0.25
"""Mean linear albedo of every texture."""
THIN_KINDS = ("bars", "mesh", "perforated", "spokes")
"""Thin-structure layers: 2-6 bars or wires (1-4 px wide, random angles), a wire mesh, a perforated plate, a
spoked wheel (hub, rim and 8-40 spokes, radial or laced)."""
MAX_BARS = 6


def _square(image: torch.Tensor) -> torch.Tensor:
    """Centre-crop to a square and resize (antialiased) to TEXTURE_SIZE: ``(3, h, w)`` -> ``(3, S, S)``."""
    h, w = image.shape[-2:]
    side = min(h, w)
    top, left = (h - side) // 2, (w - side) // 2
    crop = image[:, top : top + side, left : left + side][None]
    return F.interpolate(crop, size=(TEXTURE_SIZE, TEXTURE_SIZE), mode="bilinear", antialias=True,
                         align_corners=False)[0]


def _fractal_noise(generator: torch.Generator) -> torch.Tensor:
    """Colour fractal noise ``(3, S, S)`` in [0, 1]: random grids at octave scales, upsampled and summed."""
    total = torch.zeros(1, 3, TEXTURE_SIZE, TEXTURE_SIZE)
    for octave, cells in enumerate((4, 8, 16, 32, 64)):
        grid = torch.rand(1, 3, cells, cells, generator=generator)
        total += 0.6**octave * F.interpolate(grid, size=(TEXTURE_SIZE, TEXTURE_SIZE), mode="bicubic",
                                             align_corners=False)
    total -= total.amin()
    return (total / total.amax())[0]


@lru_cache(maxsize=1)
def texture_bank() -> torch.Tensor:
    """All textures, linear-light RGB: ``(K, 3, 256, 256)`` float32 (built once per process).

    Photographs keep their colour; grey textures are stored grey and tinted per layer at render time.
    Each is scaled to a mean of :data:`ALBEDO`.
    """
    textures = []
    for name in PHOTO_TEXTURES + GREY_TEXTURES:
        image = torch.from_numpy(getattr(data, name)()).float() / 255.0
        image = image[..., :3].permute(2, 0, 1) if image.ndim == 3 else image.expand(3, -1, -1)
        textures.append(_square(image.contiguous()))
    generator = torch.Generator().manual_seed(2024)
    textures += [_fractal_noise(generator) for _ in range(NOISE_TEXTURES)]
    linear = kornia.color.rgb_to_linear_rgb(torch.stack(textures)).clamp(0, 1)
    # the same mean albedo for all, so that a layer's brightness is set by its gain, not by its texture
    return (linear * (ALBEDO / linear.mean(dim=(1, 2, 3), keepdim=True))).clamp(0, 1).contiguous()


def _uniform(generator: torch.Generator, low: float, high: float, size: int | None = None):
    values = torch.rand(1 if size is None else size, generator=generator, dtype=torch.float64) * (high - low) + low
    return values.item() if size is None else values


class _Layers:
    """Random layer parameters of one scene (layer 0 is the background, covering everything)."""

    def __init__(self, generator, height, width, count, min_disparity, max_disparity, stops, textures,
                 texture_scale, background_slant=0.1):
        span = max_disparity - min_disparity
        n = count + 1
        self.count = n
        cx = _uniform(generator, 0.1, 0.9, n) * width
        cy = _uniform(generator, 0.1, 0.9, n) * height
        cx[0], cy[0] = width / 2, height / 2
        centre = min_disparity + span * torch.cat([
            _uniform(generator, 0.1, 0.2, 1), _uniform(generator, 0.4, 0.9, count)
        ])
        self.rx = _uniform(generator, 0.12, 0.35, n) * width
        self.ry = _uniform(generator, 0.15, 0.4, n) * height
        extent_x = torch.where(torch.arange(n) == 0, torch.tensor(float(width)), 2 * self.rx)
        extent_y = torch.where(torch.arange(n) == 0, torch.tensor(float(height)), 2 * self.ry)
        # slopes: along each axis the background changes by up to 0.1 span across the image, a layer
        # by up to 0.1 span across its own extent; 40 % of the layers stay fronto-parallel
        slanted = torch.rand(n, generator=generator, dtype=torch.float64) < 0.6
        self.b = slanted * _uniform(generator, -0.1, 0.1, n) * span / extent_x
        self.c = slanted * _uniform(generator, -0.1, 0.1, n) * span / extent_y
        # the background may slant more (a floor, a wall seen at an angle): up to background_slant span;
        # scaling the shared draw keeps the default scenes (0.1) exactly as they were
        self.b[0] *= background_slant / 0.1
        self.c[0] *= background_slant / 0.1
        self.a = centre - self.b * cx - self.c * cy  # d(x, y) = a + b x + c y
        # a plane's lowest disparity is at a corner: keep the background within [min_disparity, ...)
        corners = self.a[0] + torch.tensor([0.0, width - 1.0]).view(-1, 1) * self.b[0] \
            + torch.tensor([0.0, height - 1.0]).view(1, -1) * self.c[0]
        self.a[0] += (min_disparity - corners.min()).clamp(min=0)
        self.cx, self.cy = cx, cy
        self.angle = _uniform(generator, 0, math.pi, n)
        self.power = torch.tensor([2.0, 3.0, 6.0], dtype=torch.float64)[
            torch.randint(0, 3, (n,), generator=generator)]
        # HDR: one layer at each end of the span (-stops/2 and +stops/2), the others anywhere between
        if n == 1:
            fractions = torch.full((1,), 0.5, dtype=torch.float64)
        else:
            fractions = torch.cat([torch.tensor([0.0, 1.0], dtype=torch.float64), _uniform(generator, 0, 1, n)[2:]])
        self.log_gain = stops * (fractions[torch.randperm(n, generator=generator)] - 0.5)
        self.shade_x = _uniform(generator, -1.0, 1.0, n) / width
        self.shade_y = _uniform(generator, -1.0, 1.0, n) / height
        self.texture = torch.randint(0, textures, (n,), generator=generator)
        self.tint = _uniform(generator, 0.35, 1.0, 3 * n).view(n, 3)
        grey = (self.texture >= len(PHOTO_TEXTURES)) & (self.texture < len(PHOTO_TEXTURES) + len(GREY_TEXTURES))
        self.tint[~grey] = 0.75 + 0.25 * self.tint[~grey]  # photographs keep most of their colour
        self.tex_scale = _uniform(generator, *texture_scale, n)  # texture pixels per image pixel
        self.tex_angle = _uniform(generator, 0, 2 * math.pi, n)
        self.tex_offset = _uniform(generator, 0, TEXTURE_SIZE, 2 * n).view(n, 2)
        self.thin: list[tuple[int, str]] = []  # (layer, kind) of the thin structures
        self.flat: list[int] = []  # textureless layers
        self.periodic: list[int] = []  # stripes or grid

    def add_content(self, generator, thin_structures: float, thin_kinds: Sequence[str], textureless: float,
                    repetitive: float) -> None:
        """Turn a share of the foreground layers into thin structures, give a share flat or periodic albedos.

        Drawn after the layers' own parameters, so the layers keep their planes, gains and textures; one
        uniform per layer decides each feature, so raising a share only adds layers to those that had it.
        """
        n = self.count
        pick_thin = torch.rand(n, generator=generator, dtype=torch.float64)
        kind = torch.randint(0, len(thin_kinds), (n,), generator=generator)
        self.bar_count = torch.randint(2, MAX_BARS + 1, (n,), generator=generator)
        self.bar_angle = _uniform(generator, 0, math.pi, n * MAX_BARS).view(n, MAX_BARS)
        self.bar_offset = _uniform(generator, -0.8, 0.8, n * MAX_BARS).view(n, MAX_BARS)
        self.bar_width = _uniform(generator, 1.0, 4.0, n * MAX_BARS).view(n, MAX_BARS)
        self.wire = _uniform(generator, 1.0, 3.0, n)  # mesh wires and spokes, pixels
        self.period = _uniform(generator, 5.0, 16.0, n)  # mesh and perforation pitch, pixels
        self.hole = _uniform(generator, 0.25, 0.45, n)  # hole radius / pitch: webs of 0.1-0.5 pitch
        self.spokes = torch.randint(8, 41, (n,), generator=generator)
        self.hub = _uniform(generator, 0.08, 0.2, n)  # hub radius / wheel radius
        self.rim = _uniform(generator, 2.0, 5.0, n)  # rim width, pixels
        self.phase = _uniform(generator, 0, 2 * math.pi, n)
        pick_surface = torch.rand(n, generator=generator, dtype=torch.float64)
        self.pattern_kind = torch.randint(0, 2, (n,), generator=generator)  # 0 stripes, 1 grid
        self.pattern_period = _uniform(generator, 3.0, 16.0, n)  # pixels on the surface
        self.pattern_angle = _uniform(generator, 0, math.pi, n)
        self.pattern_contrast = _uniform(generator, 0.4, 0.9, n)
        self.flat_detail = _uniform(generator, 0.0, 0.05, n)  # what is left of the texture on a flat layer
        self.laced = torch.rand(n, generator=generator) < 0.5  # wheels: laced (crossing) spokes, or radial

        self.thin = [(k, thin_kinds[int(kind[k])]) for k in range(1, n) if pick_thin[k] < thin_structures]
        for k, name in self.thin:
            if name == "bars":  # wires run further than a solid layer's outline
                self.rx[k] *= 2
                self.ry[k] *= 2
            elif name == "spokes":  # a wheel: an elliptic outline (a circle seen at an angle)
                self.power[k] = 2.0
        self.flat = [k for k in range(n) if pick_surface[k] < textureless]
        self.periodic = [k for k in range(n) if textureless <= pick_surface[k] < textureless + repetitive]

    def left_x(self, x_right: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Left-image x of each layer's surface point seen at right-image (x, y): ``(L, H, W)``."""
        a, b, c = (v.view(-1, 1, 1) for v in (self.a, self.b, self.c))
        x_left = x_right + a
        x_left += c * y
        return x_left.div_(1 - b)

    def disparity(self, x_left: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        a, b, c = (v.view(-1, 1, 1) for v in (self.a, self.b, self.c))
        d = b * x_left
        d += a
        d += c * y
        return d

    def inside(self, x_left: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Which surface points lie within each layer's outline: ``(L, H, W)`` bool (layer 0: all)."""
        cos, sin = (f(self.angle).view(-1, 1, 1) for f in (torch.cos, torch.sin))
        dx, dy = x_left - self.cx.view(-1, 1, 1), y - self.cy.view(-1, 1, 1)
        # in place where it can be: the render is memory-bound on these (L, H, W) float64 fields
        u = cos * dx
        u += sin * dy
        u = u.abs_().div_(self.rx.view(-1, 1, 1))
        v = -sin * dx
        v += cos * dy
        v = v.abs_().div_(self.ry.view(-1, 1, 1))
        inside = torch.empty(u.shape, dtype=torch.bool)
        for k, p in enumerate(self.power.tolist()):  # a scalar power: pow's fast paths (x*x, x*x*x)
            torch.le(u[k].pow_(p).add_(v[k].pow_(p)), 1, out=inside[k])
        inside[0] = True
        for k, kind in self.thin:  # only within the outline's bounding box: thin layers cost by their size
            rows, cols = inside[k].any(1).nonzero()[:, 0], inside[k].any(0).nonzero()[:, 0]
            if len(rows):
                box = (k, slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1))
                inside[box] &= self._structure(k, kind, x_left[box], y[box[1:]])
        return inside

    def _structure(self, k: int, kind: str, x_left: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Which of the surface points ``x_left, y`` (same shape) of thin layer ``k`` are solid: bool."""
        dx, dy = x_left - self.cx[k], y - self.cy[k]
        cos, sin = math.cos(self.angle[k]), math.sin(self.angle[k])
        u, v = cos * dx + sin * dy, -sin * dx + cos * dy  # along the layer's own axes, pixels
        if kind == "bars":
            reach = max(float(self.rx[k]), float(self.ry[k]))
            solid = torch.zeros_like(dx, dtype=torch.bool)
            for j in range(int(self.bar_count[k])):
                angle = float(self.bar_angle[k, j])
                across = -math.sin(angle) * dx + math.cos(angle) * dy - float(self.bar_offset[k, j]) * reach
                solid |= across.abs() <= float(self.bar_width[k, j]) / 2
            return solid
        pitch = float(self.period[k])
        if kind == "mesh":
            wire = float(self.wire[k])
            return (u.remainder(pitch) < wire) | (v.remainder(pitch) < wire)
        if kind == "perforated":
            hu, hv = u.remainder(pitch) - pitch / 2, v.remainder(pitch) - pitch / 2
            return hu**2 + hv**2 >= (float(self.hole[k]) * pitch) ** 2
        # spokes: a hub, a rim, and evenly spaced spokes, radial or laced (crossing, tangent to the hub)
        radius = ((u / self.rx[k]) ** 2 + (v / self.ry[k]) ** 2).sqrt()
        hub = radius <= self.hub[k]
        rim = radius >= 1 - self.rim[k] / min(self.rx[k], self.ry[k])
        step = 2 * math.pi / int(self.spokes[k])
        rho, phi = torch.hypot(u, v), torch.atan2(v, u)
        if not self.laced[k]:
            offset = (phi - self.phase[k]).remainder(step)
            return hub | rim | (rho * torch.sin(torch.minimum(offset, step - offset)) <= self.wire[k] / 2)
        # spoke i lies on the line {p : p . n_i = h}, n_i at angle phase + i step; a point at (rho, phi) is on
        # such a line where phi - angle(n_i) = +-acos(h / rho): the nearest line of each sign, its distance
        h = float(self.hub[k] * min(self.rx[k], self.ry[k]))
        tangent = torch.acos(h / rho.clamp_min(h))
        spoke = hub | rim
        for sign in (1.0, -1.0):
            normal = self.phase[k] + step * torch.round((phi - sign * tangent - self.phase[k]) / step)
            spoke |= (rho * torch.cos(phi - normal) - h).abs() <= self.wire[k] / 2
        return spoke

    def _pattern(self, k: int, x_left: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """The periodic albedo of layer ``k`` (stripes or a grid, two levels around ALBEDO): ``(H, W)``."""
        cos, sin = math.cos(self.pattern_angle[k]), math.sin(self.pattern_angle[k])
        period = float(self.pattern_period[k])
        s = ((cos * x_left + sin * y) / period).remainder(1.0)
        if int(self.pattern_kind[k]) == 0:
            bright = s < 0.5
        else:
            t = ((-sin * x_left + cos * y) / period).remainder(1.0)
            bright = (s < 0.25) | (t < 0.25)
        return ALBEDO * (1 + float(self.pattern_contrast[k]) * (2 * bright.double() - 1))

    def visible(self, x_left: torch.Tensor, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Z-buffer: the nearest layer at each pixel and its disparity, ``(H, W)`` each."""
        depth = self.disparity(x_left, y).masked_fill_(~self.inside(x_left, y), -math.inf)
        disparity, label = depth.max(dim=0)
        return label, disparity

    def radiance(self, x_left: torch.Tensor, y: torch.Tensor, label: torch.Tensor, bank: torch.Tensor) -> torch.Tensor:
        """Linear radiance of the visible layer ``label`` ``(H, W)`` at each pixel's surface point: ``(3, H, W)``.

        The texture is sampled at the visible surface only (per point, so exactly as if every layer were
        sampled everywhere and the visible one picked).
        """
        x = x_left.gather(0, label[None])[0]  # the visible surface point of each pixel
        # each layer's constants at each pixel, in one look-up: cos, sin, scale, offset x, offset y, tint
        table = torch.cat([torch.cos(self.tex_angle)[:, None], torch.sin(self.tex_angle)[:, None],
                           self.tex_scale[:, None], self.tex_offset, self.tint], dim=1)
        cos, sin, scale, offset_x, offset_y, *tint = table.t()[:, label]
        tx = cos * x
        tx -= sin * y
        tx = tx.mul_(scale).add_(offset_x)
        ty = sin * x
        ty += cos * y
        ty = ty.mul_(scale).add_(offset_y)
        unit = 2.0 / (TEXTURE_SIZE - 1)  # texture pixels -> grid_sample's [-1, 1]
        grid = torch.stack([tx.mul_(unit).sub_(1.0).float(), ty.mul_(unit).sub_(1.0).float()], dim=-1).view(-1, 2)
        albedo = torch.empty(3, label.numel())
        flat_label = label.flatten()
        for k in torch.bincount(flat_label, minlength=self.count).nonzero()[:, 0].tolist():
            pixels = (flat_label == k).nonzero()[:, 0]
            if k in self.periodic:
                pattern = self._pattern(k, x.view(-1).index_select(0, pixels), y.reshape(-1).index_select(0, pixels))
                albedo.index_copy_(1, pixels, pattern.float().expand(3, -1))
                continue
            sampled = F.grid_sample(bank[self.texture[k]][None], grid.index_select(0, pixels)[None, None],
                                    mode="bilinear", padding_mode="reflection", align_corners=True)[0, :, 0]
            if k in self.flat:
                sampled = ALBEDO + float(self.flat_detail[k]) * (sampled - ALBEDO)
            albedo.index_copy_(1, pixels, sampled)
        albedo = albedo.view(3, *label.shape)
        # the shading in full (L, H, W), then picked: the same exp2 as for every layer
        log_gain = (x_left - self.cx.view(-1, 1, 1)).mul_(self.shade_x.view(-1, 1, 1))
        log_gain = log_gain.add_(self.log_gain.view(-1, 1, 1))
        log_gain += (y - self.cy.view(-1, 1, 1)).mul_(self.shade_y.view(-1, 1, 1))
        gain = log_gain.exp2_().gather(0, label[None])
        return albedo.mul_((torch.stack(tint) * gain).float())


def render_scene(
    seed: int,
    height: int = 128,
    width: int = 160,
    *,
    layers: tuple[int, int] = (2, 5),
    min_disparity: float | None = None,
    max_disparity: float | None = None,
    stops: float = 8.0,
    texture_scale: tuple[float, float] = (0.35, 0.8),
    background_slant: float = 0.1,
    thin_structures: float = 0.0,
    thin_kinds: Sequence[str] = THIN_KINDS,
    textureless: float = 0.0,
    repetitive: float = 0.0,
    margin: float = 0.0,
) -> dict:
    """Render one random scene (deterministic in ``seed``).

    Args:
        seed: the scene's seed.
        height, width: image size.
        layers: smallest and largest number of foreground layers.
        min_disparity, max_disparity: disparity range in pixels (defaults 0.02 and 0.15 of the width).
        stops: span of the layers' radiance gains in stops.
        texture_scale: range of texture pixels per image pixel (below 1 the textures are magnified,
            hence smooth at the pixel scale).
        background_slant: the background plane's disparity changes by up to this share of the
            disparity range across the image, along each axis (foreground layers: 0.1 across
            themselves); near 1 it looks like a floor or a wall at an angle. It is raised where needed
            so that it stays at or above ``min_disparity``, and is not clipped at the top: above 0.1
            its far corner may pass ``max_disparity``, up to ``min_disparity`` +
            ``max(0.2 + slant, 2 slant)`` times the range (foreground layers always stay within it).
        thin_structures: share of the foreground layers that are thin structures, of a kind drawn from
            ``thin_kinds`` (:data:`THIN_KINDS`); bars reach twice as far as a solid layer.
        thin_kinds: the kinds drawn from.
        textureless: share of the layers (background included) with a flat albedo (up to 5 % of the
            texture's contrast left).
        repetitive: share of the layers with a periodic albedo (stripes or a grid, 3-16 px period);
            ``textureless + repetitive <= 1``.
        margin: how many pixels left of its image the right camera sees (``math.inf``: all): a left
            pixel whose match ``x - d`` falls in it keeps its ground truth. The right image is the same;
            only the ground truth near the left border changes (exact: visibility is tested in closed
            form on the planes, at the match's exact position).

    Returns:
        ``{"radiance": (2, 3, H, W)`` linear float32 (left, right), ``"disparity": (1, H, W)`` left
        view, NaN where the right camera cannot see the point, ``"surface_disparity": (1, H, W)``
        the disparity of the visible surface at every left pixel (occluded ones included),
        ``"labels": (2, 1, H, W)`` int64, the visible layer of each pixel in each view (0 = background)``}``.

    Example:
        >>> scene = render_scene(0, 32, 48)
        >>> scene["radiance"].shape, scene["disparity"].shape
        (torch.Size([2, 3, 32, 48]), torch.Size([1, 32, 48]))
        >>> wide = render_scene(0, 32, 48, margin=math.inf)  # the right camera sees left of its image
        >>> bool(scene["disparity"][..., 0].isnan().all()), bool(wide["disparity"][..., 0].isnan().any())
        (True, False)
        >>> wheels = render_scene(0, 32, 48, thin_structures=1.0, thin_kinds=("spokes",), textureless=0.5)
    """
    scene = _draw_layers(seed, height, width, layers=layers, min_disparity=min_disparity,
                        max_disparity=max_disparity, stops=stops, texture_scale=texture_scale,
                        background_slant=background_slant, thin_structures=thin_structures,
                        thin_kinds=thin_kinds, textureless=textureless, repetitive=repetitive)
    return _render_layers(scene, height, width, margin=margin)


def _draw_layers(seed: int, height: int, width: int, *, layers=(2, 5), min_disparity=None, max_disparity=None,
                stops=8.0, texture_scale=(0.35, 0.8), background_slant=0.1, thin_structures=0.0,
                thin_kinds=THIN_KINDS, textureless=0.0, repetitive=0.0) -> _Layers:
    """The random layers of scene ``seed`` (the options of :func:`render_scene`), not yet rendered."""
    if height < 2 or width < 2:
        raise ValueError(f"height and width must be at least 2, got {height}x{width}")
    low, high = (int(layers[0]), int(layers[1]))
    if not 0 <= low <= high:
        raise ValueError(f"layers must be (min, max) with 0 <= min <= max, got {layers}")
    min_disparity = 0.02 * width if min_disparity is None else float(min_disparity)
    max_disparity = 0.15 * width if max_disparity is None else float(max_disparity)
    if not 0 <= min_disparity < max_disparity:
        raise ValueError(f"need 0 <= min_disparity < max_disparity, got {min_disparity}, {max_disparity}")
    if not background_slant >= 0:
        raise ValueError(f"background_slant must be >= 0, got {background_slant}")
    for name, share in (("thin_structures", thin_structures), ("textureless", textureless),
                        ("repetitive", repetitive)):
        if not 0 <= share <= 1:
            raise ValueError(f"{name} is a share in [0, 1], got {share}")
    if textureless + repetitive > 1:
        raise ValueError(f"textureless + repetitive must be <= 1, got {textureless} + {repetitive}")
    thin_kinds = tuple(thin_kinds)
    if not thin_kinds or any(k not in THIN_KINDS for k in thin_kinds):
        raise ValueError(f"thin_kinds must be a non-empty subset of {THIN_KINDS}, got {thin_kinds}")
    generator = torch.Generator().manual_seed(int(seed))
    count = int(torch.randint(low, high + 1, (1,), generator=generator))
    scene = _Layers(generator, height, width, count, min_disparity, max_disparity, stops, len(texture_bank()),
                    texture_scale, float(background_slant))
    if thin_structures or textureless or repetitive:  # nothing more is drawn otherwise: the plain scenes stay
        scene.add_content(generator, float(thin_structures), thin_kinds, float(textureless), float(repetitive))
    return scene


def _render_layers(scene: _Layers, height: int, width: int, *, margin: float = 0.0) -> dict:
    """Render drawn layers (:func:`_draw_layers`) in both views: the output of :func:`render_scene`."""
    if not margin >= 0:
        raise ValueError(f"margin must be >= 0 (pixels, or math.inf), got {margin}")
    bank = texture_bank()
    y, x = torch.meshgrid(torch.arange(height, dtype=torch.float64), torch.arange(width, dtype=torch.float64),
                          indexing="ij")
    x_left = {"left": x.expand(scene.count, -1, -1), "right": scene.left_x(x, y)}
    radiance, labels = [], []
    for view in ("left", "right"):
        label, disparity = scene.visible(x_left[view], y)
        radiance.append(scene.radiance(x_left[view], y, label, bank))
        labels.append(label)
        if view == "left":
            left_disparity = disparity

    # occlusion: the right camera sees the left pixel's point only if its z-buffer picks the same layer there
    x_right = x - left_disparity
    right_label, _ = scene.visible(scene.left_x(x_right, y), y)
    seen = (right_label == labels[0]) & (x_right >= -margin)
    ground_truth = torch.where(seen, left_disparity, torch.nan).float()
    return {
        "radiance": torch.stack(radiance).contiguous(),
        "disparity": ground_truth[None],
        "surface_disparity": left_disparity.float()[None],
        "labels": torch.stack(labels)[:, None],
    }


PROCEDURAL_EXPOSURE = ExposureSettings(evs=(-2.0, 0.0, 2.0), lighting=None, stops=4.0, response="srgb",
                                       keep_original=False)
"""The procedural scenes' default capture: EV -2, 0 and +2, no extra lighting (4 stops when one is set)."""


class ProceduralStereo(Dataset):
    """A data set of procedural scenes (:func:`render_scene`) with simulated exposure brackets.

    Item ``i`` is scene ``seed + i``, its radiance exposed as ``exposure`` says with the sensor model of
    :func:`mestereo.data.simulate_stereo_exposures` (noise seeded by ``seed + i`` too):
    ``{"stereo": (N, 2, 3, H, W), "disparity": (1, H, W), "calib": dict, "name": str}``. The
    calibration is nominal: focal length = width in pixels, baseline 1 (scene units), doffs 0.

    Args:
        length: number of items.
        height, width: image size.
        exposure: the capture (:class:`~mestereo.data.stack.ExposureSettings`, or a mapping of its fields laid
            over :data:`PROCEDURAL_EXPOSURE`): ``evs`` (``None``: EV 0 alone), an extra illumination preset
            ``lighting`` (:mod:`mestereo.data.lighting`) and its span ``stops``, the camera ``response``, a named
            ``condition``, the sensor model (``keep_original`` does not apply: there is no original pair).
        seed: first scene's seed.
        stops: span of the layers' radiance gains (the scene's own dynamic range, before any lighting).
        layers, min_disparity, max_disparity, background_slant: scene options of :func:`render_scene`.
        thin_structures, thin_kinds, textureless, repetitive, margin: the harder scene content and the
            wider right view of :func:`render_scene` (all off by default).
        transform: optional callable applied to each item dict.

    Example:
        >>> ds = ProceduralStereo(length=4, height=64, width=80)
        >>> len(ds), ds[0]["stereo"].shape
        (4, torch.Size([3, 2, 3, 64, 80]))
    """

    def __init__(
        self,
        length: int = 1000,
        height: int = 128,
        width: int = 160,
        exposure: ExposureSettings | Mapping | None = None,
        seed: int = 0,
        *,
        stops: float = 8.0,
        layers: tuple[int, int] = (2, 5),
        min_disparity: float | None = None,
        max_disparity: float | None = None,
        background_slant: float = 0.1,
        thin_structures: float = 0.0,
        thin_kinds: Sequence[str] = THIN_KINDS,
        textureless: float = 0.0,
        repetitive: float = 0.0,
        margin: float = 0.0,
        transform: Callable[[dict], dict] | None = None,
    ) -> None:
        if int(length) != length or length < 1:
            raise ValueError(f"length must be a positive integer, got {length}")
        self.length = int(length)
        self.size = (int(height), int(width))
        self.seed = int(seed)
        self.scene_options = {"layers": tuple(layers), "min_disparity": min_disparity,
                              "max_disparity": max_disparity, "stops": float(stops),
                              "background_slant": float(background_slant),
                              "thin_structures": float(thin_structures), "thin_kinds": tuple(thin_kinds),
                              "textureless": float(textureless), "repetitive": float(repetitive),
                              "margin": float(margin)}
        self.settings = exposure_settings(exposure, PROCEDURAL_EXPOSURE)
        self.transform = transform

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, index: int) -> dict:
        if not -self.length <= index < self.length:
            raise IndexError(f"index {index} out of range for {self.length} items")
        index %= self.length
        seed = self.seed + index
        scene = render_scene(seed, *self.size, **self.scene_options)
        height, width = self.size
        item = {
            "stereo": self.settings.stack(scene["radiance"], scene["disparity"], seed=seed, linear_input=True),
            "disparity": scene["disparity"],
            "calib": {"focal": float(width), "baseline": 1.0, "doffs": 0.0, "width": width, "height": height},
            "name": f"procedural-{seed:06d}",
            "evs": self.settings.exposure_values(),
        }
        return self.transform(item) if self.transform else item
