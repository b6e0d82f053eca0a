"""Scoring a scene against its ground truth: every exposure, the fused map and a per-pixel oracle.

The oracle picks, at every pixel with known ground truth, the exposure whose disparity is closest to
it (a hole is never closest unless every exposure has one there). It bounds what any per-pixel
choice among the exposures can reach, and gives the *share of oracle gain*:

    (best single exposure's bad-2 - fused bad-2) / (best single exposure's bad-2 - oracle's bad-2)

1 means the fusion captured everything the exposures hold, 0 means no better than the best single
exposure, < 0 worse than it.

Every map also gets bad-3 inside and outside a 5 px band around the ground truth's depth edges, and
the fused map, when a reference (SGBM with the same fusion) ran beside it, the help and harm rates
against it. A scene without ground truth is scored by its *agreement* with the reference's left-right
consistent pixels instead (:func:`agreement_row`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import torch

from mestereo.errors import UserError
from mestereo.evaluation.scene import SceneResult
from mestereo.evaluation.tables import (
    DEPTH_KEYS,
    DISPARITY_KEYS,
    EDGE_KEYS,
    METRIC_COLUMNS,
    REFERENCE_METRICS,
    SHARE,
    as_float,
)
from mestereo.metrics import (
    agreement_rate,
    depth_metrics,
    edge_band_metrics,
    farthest_disparity,
    help_harm,
    lr_consistent,
    metrics_on_depth,
)


def disparity_metrics(maps: torch.Tensor, gt: torch.Tensor) -> dict[str, torch.Tensor]:
    """:func:`~mestereo.metrics.depth_metrics` of ``maps`` ``(M, 1, H, W)`` against ``gt`` in disparity space, its log
    metrics floored at the scene's smallest ground-truth disparity (:func:`~mestereo.metrics.farthest_disparity`: no
    prediction farther than the farthest point, as the depth metrics take them).

    A single 0-px prediction would make them infinite; EPE, bad-k and the rest keep the maps as they are.

    Example:
        >>> gt = torch.tensor([[[[10.0, 4.0]]]]); pred = torch.tensor([[[[10.0, 0.0]]]])
        >>> m = disparity_metrics(pred, gt)
        >>> round(m["epe"].item(), 3), round(m["log10"].item(), 3)
        (2.0, 0.0)
    """
    return depth_metrics(maps, gt, log_floor=farthest_disparity(gt))


def oracle_disparity(disparities: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Per-pixel best exposure: ``(N, 1, H, W)``, gt ``(1, H, W)`` -> ``(1, H, W)``; NaN where the ground
    truth is unknown or every exposure has a hole.

    Example:
        >>> d = torch.tensor([[[[1.0, float("nan")]]], [[[3.0, 5.0]]]])
        >>> oracle_disparity(d, torch.tensor([[[2.9, 1.0]]]))
        tensor([[[3., 5.]]])
    """
    error = (disparities - gt).abs().nan_to_num(nan=math.inf)
    best = error.argmin(dim=0, keepdim=True)
    pick = disparities.gather(0, best)[0]
    return torch.where(torch.isfinite(gt), pick, torch.full_like(pick, math.nan))


def share_of_oracle_gain(best_single: float, value: float, oracle: float) -> float:
    """(best single − value) / (best single − oracle) on bad-2; NaN when the oracle gains nothing.

    Example:
        >>> share_of_oracle_gain(0.30, 0.28, 0.26)
        0.5
    """
    gain = best_single - oracle
    if not gain > 0:
        return math.nan
    return round((best_single - value) / gain, 12)


def per_map(values: Mapping[str, torch.Tensor], prefix: str, keys: Sequence[str]) -> list[dict[str, float]]:
    """``{key: (M,) tensor}`` -> one ``{prefix_key: float}`` dict per map."""
    count = len(next(iter(values.values())))
    return [{f"{prefix}_{k}": float(values[k][i]) for k in keys} for i in range(count)]


def has_ground_truth(result: SceneResult) -> bool:
    """Whether the scene has a ground-truth disparity with at least one known pixel."""
    return result.gt is not None and bool(torch.isfinite(result.gt).any())


def scene_rows(
    result: SceneResult,
    with_oracle: bool = True,
    with_depth: bool = True,
    reference: torch.Tensor | None = None,
) -> list[dict[str, object]]:
    """One row per exposure, the fused map and the oracle, with every metric and the share of oracle gain.

    Disparity-space metrics always (with bad-3 in the edge band and outside it); depth-space metrics
    (the paper's) when the scene is calibrated and ``with_depth``. Without the oracle
    (``with_oracle=False``) the share of oracle gain is NaN. ``reference``, SGBM's fused disparity
    ``(1, H, W)`` (NaN holes), adds the help and harm rates to the fused row.
    """
    if not has_ground_truth(result):
        raise UserError(f"scene {result.name}: no ground-truth disparity to score against "
                        "(mestereo infer runs without one)")
    n = result.disparities.shape[0]
    maps = [result.disparities, result.fused[None]]
    if with_oracle:
        maps.append(oracle_disparity(result.disparities, result.gt)[None])
    maps = torch.cat(maps)
    gt = result.gt.expand_as(maps)
    scores = per_map(disparity_metrics(maps, gt), "disp", DISPARITY_KEYS)
    edges = per_map(edge_band_metrics(maps, gt), "disp", EDGE_KEYS)
    scores = [{**s, **e} for s, e in zip(scores, edges, strict=True)]
    if with_depth and result.calib is not None:
        depth = per_map(metrics_on_depth(maps, gt, result.calib, cap_far=True), "depth", DEPTH_KEYS)
        scores = [{**s, **d} for s, d in zip(scores, depth, strict=True)]
    heads = [
        *({"method": result.labels[k], "kind": "exposure", "exposure": k + 1,
           "ev": "" if result.evs is None else result.evs[k]} for k in range(n)),
        {"method": "fused", "kind": "fused"},
        {"method": "oracle", "kind": "oracle"},
    ][: maps.shape[0]]
    rows = [{"scene": result.name, "method": "", "kind": "", "exposure": "", "ev": "", **h, **s}
            for h, s in zip(heads, scores, strict=True)]
    add_shares(rows)
    if reference is not None:
        compared = help_harm(result.fused[None], reference[None].to(result.fused), result.gt[None])
        keys = ("help_rate", "harm_rate", "bad3_reference_holes")  # -> REFERENCE_METRICS, in order
        rows[n].update({m.key: float(compared[k][0]) for m, k in zip(REFERENCE_METRICS, keys, strict=True)})
    return rows


def consistent_reference(left: torch.Tensor, right: torch.Tensor, max_diff: float = 1.0) -> torch.Tensor:
    """The reference's disparity on its left-right consistent pixels, NaN elsewhere: ``(N, 1, H, W)`` left and
    right maps of N exposures -> ``(1, H, W)``.

    A pixel is consistent in an exposure where :func:`~mestereo.metrics.lr_consistent` holds (within
    ``max_diff`` px); where several exposures are, the (lower) median of their values counts.

    Example:
        >>> left = torch.tensor([[[[2.0, 2.0, 2.0, 5.0]]]]); right = torch.full((1, 1, 1, 4), 2.0)
        >>> consistent_reference(left, right)
        tensor([[[nan, nan, 2., nan]]])
    """
    ok = lr_consistent(left, right, max_diff)
    values = torch.where(ok, left, torch.full_like(left, math.nan))
    return values.nanmedian(dim=0).values


def agreement_row(
    result: SceneResult, reference: torch.Tensor, tolerance: float = 2.0
) -> dict[str, object]:
    """A scene without ground truth: the share of the reference's consistent pixels (``reference``, from
    :func:`consistent_reference`) where the fused map is within ``tolerance`` px (``agree2``), the share
    of pixels the reference holds (``sgbm_density``) and the fused map's (``fused_density``)."""
    mask = torch.isfinite(reference)
    agree = agreement_rate(result.fused[None], reference[None].to(result.fused), mask[None], tolerance)
    return {"scene": result.name, "agree2": float(agree[0]), "sgbm_density": float(mask.float().mean()),
            "fused_density": float(torch.isfinite(result.fused).float().mean())}


def best_single_bad2(rows: Sequence[Mapping[str, object]]) -> float:
    return min(as_float(r["disp_bad2"]) for r in rows if r["kind"] == "exposure")


def add_shares(rows: list[dict[str, object]]) -> None:
    """Fill the share-of-oracle-gain column of one scene's (or one summary's) rows."""
    best = best_single_bad2(rows)
    oracle = next((as_float(r["disp_bad2"]) for r in rows if r["kind"] == "oracle"), math.nan)
    for r in rows:
        r[SHARE.key] = share_of_oracle_gain(best, as_float(r["disp_bad2"]), oracle)


def summarize(rows: Sequence[Mapping[str, object]]) -> list[dict[str, object]]:
    """Mean over scenes of every metric, one row per method (in the order they first appear).

    The share of oracle gain is computed from the mean bad-2 values, with the per-scene best single
    exposure averaged over scenes as the reference.
    """
    groups: dict[tuple[str, str], list[Mapping[str, object]]] = {}
    for r in rows:
        groups.setdefault((str(r["kind"]), str(r["method"])), []).append(r)
    summary = []
    for (kind, method), members in groups.items():
        s: dict[str, object] = {"method": method, "kind": kind, "exposure": members[0].get("exposure", ""),
                                "ev": members[0].get("ev", ""), "scenes": len(members)}
        for column in METRIC_COLUMNS:
            if column != SHARE.key:
                s[column] = sum(as_float(m.get(column)) for m in members) / len(members)
        summary.append(s)
    scenes: dict[str, list[Mapping[str, object]]] = {}
    for r in rows:
        scenes.setdefault(str(r["scene"]), []).append(r)
    best = sum(best_single_bad2(v) for v in scenes.values()) / len(scenes)
    oracle = next(as_float(s["disp_bad2"]) for s in summary if s["kind"] == "oracle")
    for s in summary:
        s[SHARE.key] = share_of_oracle_gain(best, as_float(s["disp_bad2"]), oracle)
    return summary


def scene_share_rows(rows: Sequence[Mapping[str, object]]) -> list[dict[str, object]]:
    """Per scene: the best single exposure, its bad-2, the fused and oracle bad-2 and the share."""
    scenes: dict[str, list[Mapping[str, object]]] = {}
    for r in rows:
        scenes.setdefault(str(r["scene"]), []).append(r)
    out = []
    for name, members in scenes.items():
        exposures = [m for m in members if m["kind"] == "exposure"]
        best = min(exposures, key=lambda m: as_float(m["disp_bad2"]))
        fused = next(m for m in members if m["kind"] == "fused")
        oracle = next(m for m in members if m["kind"] == "oracle")
        out.append({"scene": name, "best": best["method"], "best_bad2": as_float(best["disp_bad2"]),
                    "fused_bad2": as_float(fused["disp_bad2"]), "oracle_bad2": as_float(oracle["disp_bad2"]),
                    SHARE.key: as_float(fused[SHARE.key])})
    return out
