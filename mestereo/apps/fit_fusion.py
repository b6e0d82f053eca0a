"""``mestereo fit_fusion``: fit a confidence-aware disparity fusion on procedural scenes, write it as a preset.

Scenes come from :class:`mestereo.data.ProceduralStereo` under a spread of lighting presets, spans,
camera responses and exposure spacings; the configured backend matches every exposure (left and
right views) once; then a learnable :class:`~mestereo.DisparityFusion` with every measure on is
fitted to the ground truth (a differentiable bad-2), once per pyramid option; each fit is also tried with the
per-pixel weighted median in place of the blend, and the candidate with the lowest bad-2 on held-out
scenes is written as ``confident.yaml`` (and to ``fit.preset_path``).
"""

from __future__ import annotations

import sys

import hydra
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig
from tqdm import tqdm

from mestereo.apps.errors import reporting_user_errors
from mestereo.apps.io import output_dir
from mestereo.config import config_dir
from mestereo.data import ProceduralStereo
from mestereo.evaluation.tables import write_csv
from mestereo.fusion.disparity_fusion import DisparityFusion
from mestereo.fusion.fit import FusionSample, fit_fusion, fusion_error
from mestereo.pipeline import StereoFusionPipeline

EXPONENTS = ("contrast", "exposure", "consistency", "snr", "confidence")


def scene_settings(cfg: DictConfig, index: int) -> dict:
    """The capture condition of scene ``index``: the options cycle at different periods, so they mix."""
    f = cfg.fit
    n = f.exposures[index % len(f.exposures)]
    spacing = f.ev_spacings[(index // 2) % len(f.ev_spacings)]
    evs = torch.linspace(-spacing, spacing, n).tolist()  # the bracket spans +-spacing stops
    stops = f.lighting_stops[0] + (f.lighting_stops[1] - f.lighting_stops[0]) * ((index * 7) % 11) / 10
    return {
        "lighting": f.lightings[index % len(f.lightings)],
        "lighting_stops": float(stops),
        "response": f.responses[(index // 3) % len(f.responses)],
        "evs": evs,
    }


def make_samples(cfg: DictConfig, backend: torch.nn.Module, first: int, count: int, desc: str) -> list[FusionSample]:
    """Render ``count`` scenes from seed ``fit.seed + first`` and match every exposure with ``backend``."""
    pipe = StereoFusionPipeline(backend, DisparityFusion())
    samples = []
    for i in tqdm(range(first, first + count), desc=desc, unit="scene"):
        item = ProceduralStereo(length=1, height=cfg.fit.height, width=cfg.fit.width,
                                seed=cfg.fit.seed + i, **scene_settings(cfg, i))[0]
        stack = item["stereo"][None]
        with torch.no_grad():
            left, right = pipe.per_exposure(stack)[0], pipe.per_exposure_right(stack)[0]
        samples.append(FusionSample(left, item["stereo"][:, 0], item["disparity"], right))
    return samples


def preset_yaml(fusion: DisparityFusion, command: str, scores: dict[str, float]) -> str:
    """The fitted fusion as a config of the ``fusion`` group."""
    values = {name: round(getattr(fusion, name)().item(), 4) for name in (*EXPONENTS, "sigma", "tau")}
    lines = [
        "# Confidence-aware fusion (left-right consistency, texture SNR, matcher confidence, plus the paper's",
        "# contrast and well-exposedness), exponents fitted on procedural scenes by:",
        f"#   {command}",
        "# bad-2 (holes count as bad) on the held-out procedural scenes: "
        + ", ".join(f"{k} {v:.4f}" for k, v in scores.items()),
        "_target_: mestereo.fusion.disparity_fusion.DisparityFusion",
        *(f"{name}: {values[name]}" for name in EXPONENTS),
        f"sigma: {values['sigma']}",
        f"tau: {values['tau']}",
        f"window: {fusion.window}",
        f"levels: {'null' if fusion.levels is None else fusion.levels}",
        f"median_kernel: {fusion.median_kernel}",
        f"method: {fusion.method}",
        f"response: {fusion.response}",
        "learnable: false",
        "fill: false",
    ]
    return "\n".join(lines) + "\n"


def run(cfg: DictConfig) -> DisparityFusion:
    torch.manual_seed(cfg.seed)
    backend = instantiate(cfg.backend)
    train = make_samples(cfg, backend, 0, cfg.fit.scenes, "matching training scenes")
    held_out = make_samples(cfg, backend, cfg.fit.scenes, cfg.fit.validation, "matching validation scenes")
    out = output_dir()
    best, best_score, scores, curve = None, float("inf"), {}, []
    for levels in cfg.fit.levels:
        fusion = DisparityFusion(**dict(cfg.fit.init), levels=levels, learnable=True)
        bar = tqdm(total=cfg.fit.steps, desc=f"fitting (levels={levels})", unit="step")

        def step(i: int, loss: float, levels=levels, bar=bar) -> None:
            curve.append({"levels": "all" if levels is None else levels, "step": i, "soft_bad": loss})
            bar.set_postfix(loss=f"{loss:.4f}")
            bar.update()

        fit_fusion(fusion, train, cfg.fit.steps, cfg.fit.lr, cfg.fit.threshold, cfg.fit.temperature, step)
        bar.close()
        fitted = {n: getattr(fusion, n)().item() for n in (*EXPONENTS, "sigma", "tau")}
        for method in cfg.fit.methods:
            # the median picks per pixel, so it has no pyramid: try it once, with the one-level fit
            if method == "median" and levels != 1:
                continue
            frozen = DisparityFusion(**fitted, levels=levels, method=method)
            score = fusion_error(frozen, held_out, cfg.fit.threshold)
            label = f"levels={'all' if levels is None else levels}" + ("" if method == "pyramid" else f" {method}")
            scores[label] = score
            print(f"{label}: held-out bad-{cfg.fit.threshold:g} {score:.4f}", flush=True)
            if score < best_score:
                best, best_score = frozen, score
    write_csv(out / "fit_curve.csv", curve, ["levels", "step", "soft_bad"])
    # the command that reproduces the preset (where Hydra put its output is not part of it)
    command = "mestereo fit_fusion " + " ".join(a for a in sys.argv[1:] if not a.startswith("hydra."))
    text = preset_yaml(best, command.strip(), scores)
    (out / "confident.yaml").write_text(text)
    if cfg.fit.preset_path:
        with open(cfg.fit.preset_path, "w") as f:
            f.write(text)
    print(text)
    print(f"mestereo fit_fusion: wrote {out / 'confident.yaml'}")
    return best


@hydra.main(config_path=str(config_dir()), config_name="fit_fusion", version_base="1.3")
def main(cfg: DictConfig) -> None:
    with reporting_user_errors():
        run(cfg)
