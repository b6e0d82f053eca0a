"""``mestereo train``: train MEStereo-Du2CNN (procedural multi-exposure scenes by default).

Examples:
    mestereo train model=du2cnn_compact train.max_steps=20
    mestereo train train.resume=outputs/train/2026-01-01/12-00-00 <the run's overrides>   # continue exactly
    mestereo train hydra.run.dir=runs/mine fusion=learnable                # end to end through the fusion
    torchrun --nproc_per_node=2 -m mestereo.apps.train hydra.run.dir=runs/ddp   # DDP (gloo on CPU)
    mestereo train -m hydra/launcher=joblib fusion=fixed,learnable model.du2cnn.encoder.shared_weights=true,false
    mestereo train experiment=du2cnn_compact_shipped                        # the shipped weights

Everything goes into the run folder (``hydra.run.dir``, or the resumed run's folder): ``metrics.csv``,
``checkpoints/``, ``learning_curve.png``, ``validation.png``, and with ``train.evaluate`` the
``summary.csv`` that ``mestereo evaluate collect=<sweep folder>`` gathers into one table.
"""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig

from mestereo.apps.errors import reporting_user_errors
from mestereo.apps.io import output_dir
from mestereo.config import config_dir
from mestereo.training.loop import train


def run(cfg: DictConfig) -> dict:
    """Train as ``cfg`` says into the job's output folder; returns the run's summary (the kinds of the
    ``train.*`` values are checked before, by :func:`~mestereo.apps.options.check_options`)."""
    return train(cfg, output_dir())


@hydra.main(config_path=str(config_dir()), config_name="train_app", version_base="1.3")
def main(cfg: DictConfig) -> None:
    with reporting_user_errors(cfg):
        run(cfg)


if __name__ == "__main__":
    from mestereo.apps.cli import main as cli_main

    raise SystemExit(cli_main(["train", *sys.argv[1:]]))
