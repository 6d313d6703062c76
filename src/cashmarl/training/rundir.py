"""The run folder ``runs/<name>/`` and its layout.

```
runs/<name>/
  config.yaml        resolved config (every field, after presets and overrides)
  metrics.csv        one row per (chunk end, seed): training metrics and, where evaluated, eval/id_* and eval/ood_*
  tensorboard/       TensorBoard event files (seed means)
  checkpoints/<u>/   orbax checkpoints named by the update counter u (newest `run.keep_checkpoints` kept)
  final_eval.json    final greedy evaluation, per seed and mean ± std over seeds
```
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from cashmarl.io import atomic_write_text, check_output_dir
from cashmarl.training import config as config_lib


@dataclass(frozen=True)
class RunDir:
    """Paths inside one run folder."""

    root: Path

    @property
    def config_path(self) -> Path:
        return self.root / "config.yaml"

    @property
    def metrics_path(self) -> Path:
        return self.root / "metrics.csv"

    @property
    def tensorboard_dir(self) -> Path:
        return self.root / "tensorboard"

    @property
    def checkpoint_dir(self) -> Path:
        return self.root / "checkpoints"

    @property
    def final_eval_path(self) -> Path:
        return self.root / "final_eval.json"


def check_can_create(root: str | os.PathLike, overwrite: bool = False) -> RunDir:
    """Checks, writing nothing, that :func:`create` can make a run folder at ``root``.

    Raises:
      ValueError: ``root`` is a file, lies in a folder we cannot write, or already holds a run (resume it with
        ``--resume``, or pass ``overwrite``).
    """
    run = RunDir(Path(root))
    check_output_dir(run.root, what="run folder")
    if run.config_path.exists() and not overwrite:
        raise ValueError(f"{run.root} already holds a run; resume it with --resume {run.root} or choose another folder")
    return run


def create(root: str | os.PathLike, config: config_lib.TrainConfig, overwrite: bool = False) -> RunDir:
    """Creates a fresh run folder and writes its ``config.yaml``.

    Raises:
      ValueError: see :func:`check_can_create`.
    """
    run = check_can_create(root, overwrite=overwrite)
    run.root.mkdir(parents=True, exist_ok=True)
    if overwrite:
        for stale in (run.metrics_path, run.final_eval_path):
            stale.unlink(missing_ok=True)
        if run.checkpoint_dir.exists():
            import shutil

            shutil.rmtree(run.checkpoint_dir)
        if run.tensorboard_dir.exists():
            import shutil

            shutil.rmtree(run.tensorboard_dir)
    write_config(run, config)
    return run


def write_config(run: RunDir, config: config_lib.TrainConfig) -> None:
    """Writes (atomically) the run folder's ``config.yaml``: at creation, and again when a resume changes
    :data:`~cashmarl.training.config.NON_RESULT_FIELDS`."""
    atomic_write_text(run.config_path, config_lib.dump_yaml(config))


def open_existing(root: str | os.PathLike) -> tuple[RunDir, config_lib.TrainConfig]:
    """Opens a run folder to resume it: returns its paths and its validated config."""
    run = RunDir(Path(root))
    if not run.config_path.is_file():
        raise ValueError(f"{run.root} is not a run folder (no config.yaml)")
    return run, config_lib.load_yaml_file(run.config_path)
