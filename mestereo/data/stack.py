"""Multi-exposure stereo stacks from one real pair: the settings every simulating data set shares."""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace

import torch

from mestereo.data.conditions import condition as named_condition
from mestereo.data.exposure import DEFAULT_FULL_WELL, DEFAULT_READ_NOISE, simulate_stereo_exposures
from mestereo.data.lighting import stereo_illumination

SENSOR_OPTIONS = ("gamma", "noise", "full_well", "read_noise", "quantize", "same_noise")


@dataclass(frozen=True)
class ExposureSettings:
    """How a data set without real exposures simulates them around its original pair.

    Attributes:
        evs: strictly increasing exposure values; ``None`` keeps the original pair alone (N = 1).
        lighting: illumination preset of :mod:`mestereo.data.lighting` applied to the scene, or
            ``None`` for the scene as it is.
        stops: span of the lighting preset.
        response: camera response of the simulated exposures.
        keep_original: without lighting, the EV 0 slot holds the original pair unchanged (rather
            than its re-simulated, noisy copy).
        gamma, noise, full_well, read_noise, quantize, same_noise: the sensor model of
            :func:`mestereo.data.simulate_stereo_exposures`.
    """

    evs: tuple[float, ...] | None = (-2.0, 0.0, 2.0)
    lighting: str | None = None
    stops: float = 6.0
    response: str = "srgb"
    keep_original: bool = True
    gamma: float = 2.2
    noise: bool = True
    full_well: float = DEFAULT_FULL_WELL
    read_noise: float = DEFAULT_READ_NOISE
    quantize: bool = True
    same_noise: bool = False

    @classmethod
    def create(cls, base: ExposureSettings | None = None, *, condition: str | None = None,
               **options) -> ExposureSettings:
        """``options`` (any of the fields) laid over ``base`` (default: the class defaults); a named
        ``condition`` (:data:`mestereo.data.conditions.CONDITIONS`) then replaces evs/lighting/stops/response.

        Example:
            >>> ExposureSettings.create(condition="spot7_filmic_ev2").response
            'filmic'
            >>> ExposureSettings.create(evs=None).exposure_values()
            [0.0]
        """
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - names)
        if unknown:
            raise ValueError(f"{unknown[0]} is not an exposure setting: they are {sorted(names | {'condition'})}, "
                             f"got {unknown}")
        if "evs" in options and options["evs"] is not None:
            evs = options["evs"]
            if isinstance(evs, (str, int, float)) or not isinstance(evs, Sequence) or not all(
                    _is_number(ev) for ev in evs):
                raise TypeError(f"evs must be a sequence of exposure values or None, got {evs!r}")
            options["evs"] = tuple(float(ev) for ev in evs)
        if "stops" in options:
            if not _is_number(options["stops"]):
                raise TypeError(f"stops must be a number of stops, got {options['stops']!r}")
            options["stops"] = float(options["stops"])
        settings = replace(base if base is not None else cls(), **options)
        if condition is not None:
            chosen = named_condition(condition)
            settings = replace(settings, **{**chosen, "evs": tuple(chosen["evs"])})
        return settings

    def exposure_values(self) -> list[float]:
        """The EV of every exposure of :meth:`stack`'s result, darkest first (the original pair is EV 0)."""
        if self.evs is None:
            return [0.0]
        return list(self.evs)

    def stack(
        self, pair: torch.Tensor, disparity: torch.Tensor | None = None, seed: int = 0, linear_input: bool = False
    ) -> torch.Tensor:
        """Pair ``(2, 3, H, W)`` in [0, 1] (and its left disparity ``(1, H, W)``) -> ``(N, 2, 3, H, W)``.

        With ``linear_input=True`` the pair is linear radiance (no original to keep: ``evs=None``
        means the single exposure EV 0).

        Example:
            >>> ExposureSettings(evs=(-1.0, 0.0, 1.0)).stack(torch.rand(2, 3, 6, 8)).shape
            torch.Size([3, 2, 3, 6, 8])
        """
        evs = self.evs
        if evs is None:
            if not linear_input:
                return pair[None]
            evs = (0.0,)
        field = None
        if self.lighting not in (None, "uniform"):
            if disparity is None:
                raise ValueError(f"lighting {self.lighting!r} needs the disparity to light the right view")
            field = stereo_illumination(self.lighting, disparity, stops=self.stops)[0]
        sensor = {f.name: getattr(self, f.name) for f in fields(self) if f.name in SENSOR_OPTIONS}
        stack = simulate_stereo_exposures(pair, evs, illumination=field, response=self.response,
                                          linear_input=linear_input, seed=seed, **sensor)
        if self.keep_original and field is None and not linear_input and 0.0 in evs:
            stack[evs.index(0.0)] = pair
        return stack


BRACKET = ExposureSettings()
"""The default bracket around an original pair: EV -2, 0 and +2, no lighting, the original kept as EV 0."""


def exposure_settings(exposure: ExposureSettings | Mapping | None, default: ExposureSettings) -> ExposureSettings:
    """A data set's ``exposure`` argument as settings: ``None`` gives ``default``, a mapping of fields (and
    ``condition``) is laid over it (what a config's ``dataset.exposure`` node holds), settings pass as they are.

    Example:
        >>> exposure_settings({"evs": [-1, 1]}, ExposureSettings(lighting="ramp"))
        ... # doctest: +ELLIPSIS
        ExposureSettings(evs=(-1.0, 1.0), lighting='ramp', ...)
    """
    if exposure is None:
        return default
    if isinstance(exposure, ExposureSettings):
        return exposure
    if not isinstance(exposure, Mapping):
        raise TypeError(f"exposure must be ExposureSettings, a mapping of its fields or None, "
                        f"got {type(exposure).__name__}")
    try:
        return ExposureSettings.create(default, **{str(k): v for k, v in exposure.items()})
    except (TypeError, ValueError) as error:
        # the mapping is a data set's exposure node: name its key as the config spells it (exposure.evs)
        raise type(error)(f"exposure.{error}") from error


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)

