"""Where the Hydra configs live, in a source checkout and in an installed wheel alike."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra


def config_dir() -> Path:
    """Absolute path of the folder that holds ``config.yaml`` and the config groups.

    A source checkout uses the top-level ``conf/``; an installed package uses the copy shipped
    inside it as ``mestereo/conf`` (see ``pyproject.toml``).
    """
    checkout = Path(__file__).resolve().parent.parent / "conf"
    if (checkout / "config.yaml").is_file():
        return checkout
    shipped = Path(str(resources.files("mestereo") / "conf"))
    if (shipped / "config.yaml").is_file():
        return shipped
    raise FileNotFoundError("mestereo's Hydra configs were not found (conf/config.yaml is missing)")


def compose(overrides: list[str] | None = None, config_name: str = "config"):
    """Compose ``config.yaml`` with command-line style overrides, outside any Hydra app.

    Args:
        overrides: a list of overrides such as ``["backend=sgbm"]`` (not one string); None: none.
        config_name: the primary config, a file of the config folder without ``.yaml``.

    Example:
        >>> cfg = compose(["fusion=learnable"])
        >>> cfg.fusion.learnable
        True
    """
    if isinstance(overrides, str):
        # Hydra would read each character as an override ("Error parsing override 'b'")
        raise TypeError(f"overrides must be a list of strings such as ['backend=sgbm'], got the string {overrides!r} "
                        "(the config's name goes in config_name)")
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides or []))
