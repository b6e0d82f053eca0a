"""``mestereo fit_fusion``: fit a confidence-aware disparity fusion on procedural scenes, write it as a preset.

Scenes come from the ``data`` group (procedural scenes, :class:`mestereo.data.ProceduralStereo`, whose options
such as ``data.dataset.thin_structures`` apply) under a spread of lighting presets, spans, camera responses
and exposure spacings; the backend of ``cfg.pipeline`` matches every exposure (left and right views) once;
then a learnable :class:`~mestereo.DisparityFusion` with every measure on is fitted to the ground truth
(a differentiable bad-2), once per pyramid option; each fit is also tried with the per-pixel weighted median
in place of the blend, and the candidate with the lowest bad-2 on held-out scenes is written as
``confident.yaml`` (and to ``fit.preset_path``). Its settings, the run folder and the files it is to write
are checked first, before a scene is matched.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import hydra
import torch
from hydra.utils import get_object, instantiate
from omegaconf import DictConfig, OmegaConf
from safetensors.torch import save_file
from tqdm import tqdm

from mestereo.apps.errors import reporting_user_errors
from mestereo.apps.io import output_dir
from mestereo.apps.options import is_integer
from mestereo.config import config_dir
from mestereo.data import LIGHTINGS, ProceduralStereo
from mestereo.errors import UserError
from mestereo.evaluation.tables import write_csv
from mestereo.fusion.disparity_fusion import DisparityFusion
from mestereo.fusion.fit import (
    OBJECTIVES,
    FusionSample,
    fit_fusion,
    fit_learned_fusion,
    fit_residual,
    fusion_error,
    learned_samples,
)
from mestereo.fusion.learned import LearnedFusion
from mestereo.pipeline import StereoFusionPipeline
from mestereo.sensor import RESPONSES

EXPONENTS = ("contrast", "exposure", "consistency", "snr", "confidence")


def scene_settings(cfg: DictConfig, index: int, exposures=None) -> dict:
    """The capture condition of scene ``index``: the options cycle at different periods, so they mix.

    ``exposures``: the exposure counts to cycle through (default ``fit.exposures``)."""
    f = cfg.fit
    exposures = f.exposures if exposures is None else exposures
    n = exposures[index % len(exposures)]
    spacing = f.ev_spacings[(index // 2) % len(f.ev_spacings)]
    evs = torch.linspace(-spacing, spacing, n).tolist()  # the bracket spans +-spacing stops
    stops = f.lighting_stops[0] + (f.lighting_stops[1] - f.lighting_stops[0]) * ((index * 7) % 11) / 10
    return dict(zip(CAPTURE_KEYS, (f.lightings[index % len(f.lightings)], float(stops),
                                   f.responses[(index // 3) % len(f.responses)], evs)))


# what the fit sets on every scene, and of its capture (dataset.exposure); the other options are the user's
SCENE_KEYS = ("length", "height", "width", "seed")
CAPTURE_KEYS = ("lighting", "stops", "response", "evs")


def data_options(cfg: DictConfig) -> dict:
    """The options of ``cfg.data.dataset`` the fit leaves to the user (for the weights' JSON; JSON has no inf)."""
    options = OmegaConf.to_container(cfg.data.dataset, resolve=True)
    for key in ("_target_", *SCENE_KEYS):
        options.pop(key, None)
    exposure = options.pop("exposure", None) or {}
    sensor = {k: v for k, v in exposure.items() if k not in ("condition", "keep_original", *CAPTURE_KEYS)}
    if sensor:
        options["exposure"] = sensor
    return {k: str(v) if isinstance(v, float) and not math.isfinite(v) else v for k, v in options.items()}


def check_data(cfg: DictConfig) -> None:
    """A :class:`UserError` unless ``cfg.data.dataset`` renders procedural scenes (exact disparity, any lighting)."""
    target = cfg.data.get("dataset", {}).get("_target_")
    found = get_object(target) if target else None
    if not (isinstance(found, type) and issubclass(found, ProceduralStereo)):
        raise UserError(f"fit_fusion renders its scenes under chosen lightings and exposures: data="
                        f"{cfg.data.get('name', '?')} is not procedural (data=procedural or data=procedural_hard)")


def setting(cfg: DictConfig, key: str) -> object:
    """The value of the dotted ``key`` in ``cfg``, as plain Python (lists and mappings too)."""
    value = OmegaConf.select(cfg, key)
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def is_number(value: object) -> bool:
    """Whether ``value`` is a finite number (an integer or a float)."""
    return (is_integer(value) or isinstance(value, float)) and math.isfinite(value)


def require(cfg: DictConfig, key: str, test, what: str) -> None:
    """A :class:`UserError` ``<key> must be <what>, got <value>`` unless ``test(value)``."""
    value = setting(cfg, key)
    if not test(value):
        raise UserError(f"{key} must be {what}, got {value!r}")


def listing(test):
    """A test of a non-empty list whose every item passes ``test``."""
    return lambda value: isinstance(value, list) and bool(value) and all(test(v) for v in value)


def check_output(key: str, path: object) -> None:
    """A :class:`UserError` unless the folder of the file ``path`` (``key``; ``None``: not written) is one to
    write in."""
    if path is None:
        return
    folder = Path(str(path)).expanduser().parent
    if not folder.is_dir():
        raise UserError(f"{key}={path}: there is no folder {folder}")
    if not os.access(folder, os.W_OK):
        raise UserError(f"{key}={path}: cannot write in {folder}")


def check_methods(key: str, methods: list, build) -> None:
    """A :class:`UserError` for the first of ``methods`` that ``build(method=...)`` (the fusion) refuses."""
    for method in methods:
        try:
            build(method=method)
        except ValueError as error:
            raise UserError(f"{key}: {error}") from None


def check_settings(cfg: DictConfig) -> None:
    """A :class:`UserError` for the first ``fit.*`` (and with fusion=learned ``learned.*``) setting of the wrong
    kind, out of range or naming what the fit does not have: checked before any scene is matched."""
    count, steps = "an integer >= 1", "an integer >= 0"
    positive = "a number > 0"
    for key in ("fit.height", "fit.width"):
        require(cfg, key, lambda v: is_integer(v) and v >= 1, count)
    require(cfg, "fit.seed", is_integer, "an integer")
    require(cfg, "fit.lightings", listing(lambda v: v in LIGHTINGS), f"a non-empty list of {', '.join(LIGHTINGS)}")
    require(cfg, "fit.lighting_stops", lambda v: isinstance(v, list) and len(v) == 2 and all(map(is_number, v)),
            "two numbers (the least and the most stops)")
    require(cfg, "fit.responses", listing(lambda v: v in RESPONSES), f"a non-empty list of {', '.join(RESPONSES)}")
    require(cfg, "fit.ev_spacings", listing(lambda v: is_number(v) and v > 0), "a non-empty list of numbers > 0")
    require(cfg, "fit.threshold", lambda v: is_number(v) and v > 0, positive)
    check_output("fit.preset_path", setting(cfg, "fit.preset_path"))
    section = "learned" if is_learned(cfg) else "fit"
    for key in ("scenes", "validation"):
        require(cfg, f"{section}.{key}", lambda v: is_integer(v) and v >= 1, count)
    require(cfg, f"{section}.exposures", listing(lambda v: is_integer(v) and v >= 2),
            "a non-empty list of exposure counts >= 2")
    require(cfg, f"{section}.steps", lambda v: is_integer(v) and v >= 0, steps)
    for key in ("lr", "temperature"):
        require(cfg, f"{section}.{key}", lambda v: is_number(v) and v > 0, positive)
    if is_learned(cfg):
        check_learned(cfg)
        return
    require(cfg, "fit.levels", listing(lambda v: v is None or (is_integer(v) and v >= 1)),
            "a non-empty list of pyramid levels (integers >= 1, or null: all)")
    methods = setting(cfg, "fit.methods")
    require(cfg, "fit.methods", lambda v: isinstance(v, list) and bool(v), "a non-empty list")
    check_methods("fit.methods", methods, DisparityFusion)
    if "median" in methods and 1 not in setting(cfg, "fit.levels"):
        raise UserError(f"fit.methods={methods}: the median is tried with the levels=1 fit only, and "
                        f"fit.levels={setting(cfg, 'fit.levels')} has no 1")
    init = setting(cfg, "fit.init")
    try:
        DisparityFusion(**init, learnable=True)
    except (TypeError, ValueError) as error:
        raise UserError(f"fit.init: {error}") from None


def check_learned(cfg: DictConfig) -> None:
    """The ``learned.*`` part of :func:`check_settings`, and the ``fusion.*`` options; ``learned.init`` must be
    weights that fit that fusion."""
    require(cfg, "learned.batch", lambda v: is_integer(v) and v >= 1, "an integer >= 1")
    require(cfg, "learned.crop", lambda v: v is None or (isinstance(v, list) and len(v) == 2 and all(
        is_integer(c) and c >= 1 for c in v)), "two integers >= 1 (height, width), or null")
    require(cfg, "learned.epe_weight", lambda v: is_number(v) and v >= 0, "a number >= 0")
    require(cfg, "learned.residual_steps", lambda v: is_integer(v) and v >= 0, "an integer >= 0")
    require(cfg, "learned.objectives", listing(lambda v: v in OBJECTIVES),
            f"a non-empty list of {', '.join(OBJECTIVES)}")
    methods = setting(cfg, "learned.methods")
    require(cfg, "learned.methods", lambda v: isinstance(v, list) and bool(v), "a non-empty list")
    check_methods("learned.methods", methods, lambda method: LearnedFusion(consistency=False, method=method))
    require(cfg, "learned.name", lambda v: isinstance(v, str) and v and Path(v).name == v,
            "a file name (no folder)")
    check_output("learned.weights_path", setting(cfg, "learned.weights_path"))
    try:
        template = learned_template(cfg)
    except ValueError as error:  # its words start with the option: "sigma must be positive, ..."
        raise UserError(f"fusion.{error}") from None
    except TypeError as error:  # an option it does not have
        raise UserError(f"fusion: {error}") from None
    init = setting(cfg, "learned.init")
    if init is not None:
        try:
            template.load(init)
        except (FileNotFoundError, ValueError) as error:
            raise UserError(f"learned.init={init}: {error}") from None


def scene(cfg: DictConfig, index: int, exposures=None) -> dict:
    """Scene ``fit.seed + index``: ``cfg.data.dataset`` with the fit's size and seed and the scene's capture
    settings (:func:`scene_settings`) laid over it; the item of a one-scene data set."""
    f = cfg.fit
    dataset = instantiate(cfg.data.dataset, length=1, height=f.height, width=f.width, seed=f.seed + index,
                          exposure=scene_settings(cfg, index, exposures))
    return dataset[0]


def make_samples(
    cfg: DictConfig, pipe: StereoFusionPipeline, first: int, count: int, desc: str, exposures=None
) -> list[FusionSample]:
    """Render ``count`` scenes from seed ``fit.seed + first``; ``pipe`` matches every exposure (both views)."""
    samples = []
    for i in tqdm(range(first, first + count), desc=desc, unit="scene"):
        item = scene(cfg, i, exposures)
        stack = item["stereo"][None]
        with torch.no_grad():
            left, right = pipe.per_exposure(stack)[0], pipe.per_exposure_right(stack)[0]
        samples.append(FusionSample(left, item["stereo"][:, 0], item["disparity"], right))
    return samples


def preset_text(header: list[str], preset: DictConfig) -> str:
    """A preset file: the ``header`` lines as comments, then ``preset`` as YAML."""
    return "".join(f"# {line}\n" for line in header) + OmegaConf.to_yaml(preset)


def score_line(scores: dict[str, float]) -> str:
    """The header line with the held-out scores of every candidate."""
    return "bad-2 (holes count as bad) on the held-out procedural scenes: " + ", ".join(
        f"{k} {v:.4f}" for k, v in scores.items())


def confident_preset(fusion: DisparityFusion) -> DictConfig:
    """The fitted fusion as a config of the ``fusion`` group (what ``instantiate`` turns back into it, frozen)."""
    return OmegaConf.create({
        "_target_": "mestereo.fusion.disparity_fusion.DisparityFusion",
        **{name: round(getattr(fusion, name)().item(), 4) for name in (*EXPONENTS, "sigma", "tau")},
        "window": int(fusion.window),
        "levels": None if fusion.levels is None else int(fusion.levels),
        "median_kernel": int(fusion.median_kernel),
        "method": str(fusion.method),
        "response": fusion.response,
        "learnable": False,
        "fill": True,
    })


#: What each preset is: the first lines of its header.
CONFIDENT_ABOUT = ("Confidence-aware fusion (left-right consistency, texture SNR, matcher confidence, plus the paper's",
                   "contrast and well-exposedness), exponents fitted on procedural scenes by:")
LEARNED_ABOUT = ("The learned fusion (mestereo.fusion.learned.LearnedFusion): a small CNN shared by the exposures,",
                 "with the confidence measures as its inputs, fitted on procedural scenes by:")


def preset_header(about: tuple[str, ...], command: str, scores: dict[str, float]) -> list[str]:
    """The comment lines above a preset: what it is (``CONFIDENT_ABOUT`` or ``LEARNED_ABOUT``), the command that
    fitted it, its held-out scores, and what its fill does."""
    return [
        *about,
        f"  {command}",
        score_line(scores),
        "fill: what no exposure matched, filled edge-aware from the left images (false: NaN holes)",
    ]


def is_learned(cfg: DictConfig) -> bool:
    """Whether the configured fusion is a :class:`~mestereo.fusion.learned.LearnedFusion`."""
    return str(cfg.fusion.get("_target_", "")).endswith("LearnedFusion")


def learned_base(cfg: DictConfig) -> dict:
    """The options of ``cfg.fusion`` (a learned fusion) that every fitted network is built with: no weights, no fill."""
    base = {**OmegaConf.to_container(cfg.fusion, resolve=True), "weights": None, "fill": False}
    base.pop("_target_", None)
    return base


def learned_template(cfg: DictConfig) -> LearnedFusion:
    """A :class:`~mestereo.fusion.learned.LearnedFusion` built with :func:`learned_base`."""
    return LearnedFusion(**learned_base(cfg))


def learned_preset(cfg: DictConfig, method: str, name: str, residual: bool = False) -> DictConfig:
    """The fitted learned fusion (weights ``name``, blend ``method``, with or without its fitted ``residual``, the
    rest from ``cfg.fusion``) as a config of the ``fusion`` group."""
    f = cfg.fusion
    return OmegaConf.create({
        "_target_": "mestereo.fusion.learned.LearnedFusion",
        "weights": name,
        "consistency": bool(f.consistency),
        "method": method,
        "residual": bool(residual),
        "channels": [int(c) for c in f.channels],
        "window": int(f.window),
        "response": f.response,
        "sigma": float(f.sigma),
        "tau": float(f.tau),
        "fill": True,
        "fill_sigma": float(f.fill_sigma),
    })


def write_preset(text: str, out: Path, name: str, preset_path: str | None) -> None:
    """``text`` as ``out/name``, and at ``preset_path`` too when set."""
    (out / name).write_text(text)
    if preset_path:
        Path(preset_path).write_text(text)


def residual_candidate(cfg: DictConfig, base: dict, best: dict, method: str, prepared: list, held_out: list,
                       curve: list, out: Path) -> tuple[float, dict]:
    """The chosen network (state ``best``, blend ``method``) with a residual fitted on ``prepared``: its held-out
    score and its state. The fit's curve is appended to ``curve`` and written."""
    lc = cfg.learned
    fusion = instantiate({"_target_": "mestereo.fusion.learned.LearnedFusion", **base, "residual": True})
    fusion.load_state_dict(best, strict=False)  # the chosen network; the residual starts at 0
    fusion.method = method
    bar = tqdm(total=lc.residual_steps, desc="fitting the residual", unit="step")

    def step(i: int, loss: float) -> None:
        curve.append({"objective": "residual", "step": i, "loss": loss})
        bar.set_postfix(loss=f"{loss:.4f}")
        bar.update()

    fit_residual(fusion, prepared, lc.residual_steps, lc.lr, lc.batch, cfg.fit.threshold, lc.temperature,
                 lc.epe_weight, cfg.seed, step)
    bar.close()
    write_csv(out / "fit_curve.csv", curve, ["objective", "step", "loss"])
    score = fusion_error(fusion, held_out, cfg.fit.threshold)
    print(f"with the residual: held-out bad-{cfg.fit.threshold:g} {score:.4f}", flush=True)
    return score, {k: v.detach().clone() for k, v in fusion.state_dict().items()}


def run_learned(cfg: DictConfig, out: Path) -> torch.nn.Module:
    """Fit a :class:`~mestereo.fusion.learned.LearnedFusion`'s network on procedural scenes, writing into ``out``;
    returns the best."""
    torch.manual_seed(cfg.seed)
    lc = cfg.learned
    start = time.perf_counter()
    pipe = instantiate(cfg.pipeline)
    train = make_samples(cfg, pipe, 0, lc.scenes, "matching training scenes", lc.exposures)
    held_out = make_samples(cfg, pipe, lc.scenes, lc.validation, "matching validation scenes", lc.exposures)
    base = learned_base(cfg)
    prepared = learned_samples(learned_template(cfg), train)
    scores, curve, best, best_score, best_label = {}, [], None, float("inf"), None
    confident = instantiate({**OmegaConf.to_container(OmegaConf.load(config_dir() / "fusion" / "confident.yaml")),
                             "fill": False})
    scores["confident"] = fusion_error(confident, held_out, cfg.fit.threshold)
    print(f"confident preset: held-out bad-{cfg.fit.threshold:g} {scores['confident']:.4f}", flush=True)
    for objective in lc.objectives:
        torch.manual_seed(cfg.seed)
        fusion = learned_template(cfg)
        if lc.init is not None:
            fusion.load(lc.init)  # weights that fit: check_learned tried them
        bar = tqdm(total=lc.steps, desc=f"fitting the learned fusion ({objective})", unit="step")

        def step(i: int, loss: float, objective=objective, bar=bar) -> None:
            curve.append({"objective": objective, "step": i, "loss": loss})
            bar.set_postfix(loss=f"{loss:.4f}")
            bar.update()

        fit_learned_fusion(fusion, prepared, lc.steps, lc.lr, lc.batch, objective, cfg.fit.threshold,
                           lc.temperature, lc.epe_weight, cfg.seed, step, lc.crop)
        bar.close()
        write_csv(out / "fit_curve.csv", curve, ["objective", "step", "loss"])
        for method in lc.methods:
            fusion.method = method
            score = fusion_error(fusion, held_out, cfg.fit.threshold)
            label = f"{objective} {method}"
            scores[label] = score
            print(f"{label}: held-out bad-{cfg.fit.threshold:g} {score:.4f}", flush=True)
            if score < best_score:
                best_score, best_label = score, label
                best = {k: v.detach().clone() for k, v in fusion.state_dict().items()}
        # what is measured is on disk as it comes
        (out / "scores.json").write_text(json.dumps(scores, indent=2) + "\n")
    objective, method = best_label.split()
    residual = False
    if lc.residual_steps:
        label = f"{best_label} + residual"
        scores[label], state = residual_candidate(cfg, base, best, method, prepared, held_out, curve, out)
        (out / "scores.json").write_text(json.dumps(scores, indent=2) + "\n")
        if scores[label] < best_score:
            residual, best_score, best_label, best = True, scores[label], label, state
    command = "mestereo fit_fusion " + " ".join(a for a in sys.argv[1:] if not a.startswith("hydra."))
    name = str(lc.name)
    weights = out / f"{name}.safetensors"
    save_file(best, str(weights))
    info = {
        "learned_fusion": {**base, "method": method, "residual": residual, "fill": True},
        "command": command.strip(),
        "objective": objective,
        "backend": OmegaConf.to_container(cfg.backend, resolve=True),
        "data": {
            "generator": str(cfg.data.dataset._target_),
            "options": data_options(cfg),
            "train_scenes": int(lc.scenes),
            "validation_scenes": int(lc.validation),
            "seeds": [int(cfg.fit.seed), int(cfg.fit.seed + lc.scenes + lc.validation - 1)],
            "size": [int(cfg.fit.height), int(cfg.fit.width)],
            "lightings": list(cfg.fit.lightings),
            "lighting_stops": list(cfg.fit.lighting_stops),
            "responses": list(cfg.fit.responses),
            "ev_spacings": list(cfg.fit.ev_spacings),
            "exposures": list(lc.exposures),
        },
        "fit": {k: OmegaConf.to_container(lc, resolve=True)[k] for k in ("steps", "lr", "batch", "crop", "temperature",
                                                                        "epe_weight", "objectives", "methods",
                                                                        "init", "residual_steps")},
        "scores": {"metric": f"bad-{cfg.fit.threshold:g} on the held-out procedural scenes, holes count as bad",
                   **{k: round(v, 5) for k, v in scores.items()}},
        "chosen": best_label,
        "parameters": int(sum(v.numel() for v in best.values())),
        "minutes": round((time.perf_counter() - start) / 60, 2),
        "machine": f"{platform.machine()}, {torch.get_num_threads()} torch thread(s), torch {torch.__version__}",
    }
    (out / f"{name}.json").write_text(json.dumps(info, indent=2) + "\n")
    preset = learned_preset(cfg, method, name, residual)
    text = preset_text(preset_header(LEARNED_ABOUT, command.strip(), scores), preset)
    if lc.weights_path:
        target = Path(lc.weights_path)
        target.write_bytes(weights.read_bytes())
        target.with_suffix(".json").write_text(json.dumps(info, indent=2) + "\n")
    write_preset(text, out, "learned.yaml", cfg.fit.preset_path)
    print(text)
    print(f"mestereo fit_fusion: chose {best_label} (held-out bad-{cfg.fit.threshold:g} {best_score:.4f}); "
          f"wrote {weights}")
    fusion = instantiate({"_target_": "mestereo.fusion.learned.LearnedFusion", **base, "residual": residual})
    fusion.load_state_dict(best)
    fusion.method = method
    return fusion


def run(cfg: DictConfig) -> torch.nn.Module:
    # what the user gave, checked before a scene is matched
    out = output_dir()
    check_data(cfg)
    if is_learned(cfg) and cfg.fusion.get("residual"):
        raise UserError("fit_fusion fits the network first, then its residual when learned.residual_steps > 0 "
                        "(kept only if it wins on the held-out scenes): leave fusion.residual false")
    check_settings(cfg)
    if is_learned(cfg):
        return run_learned(cfg, out)
    torch.manual_seed(cfg.seed)
    pipe = instantiate(cfg.pipeline)
    train = make_samples(cfg, pipe, 0, cfg.fit.scenes, "matching training scenes")
    held_out = make_samples(cfg, pipe, cfg.fit.scenes, cfg.fit.validation, "matching validation scenes")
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
    text = preset_text(preset_header(CONFIDENT_ABOUT, command.strip(), scores), confident_preset(best))
    write_preset(text, out, "confident.yaml", cfg.fit.preset_path)
    print(text)
    print(f"mestereo fit_fusion: wrote {out / 'confident.yaml'}")
    return best


@hydra.main(config_path=str(config_dir()), config_name="fit_fusion", version_base="1.3")
def main(cfg: DictConfig) -> None:
    with reporting_user_errors(cfg):
        run(cfg)
