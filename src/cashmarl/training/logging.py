"""Metrics logging: a CSV file (the source of truth, resumable), TensorBoard events, optional W&B.

One CSV row per (log point, seed). On resume the CSV is truncated to the rows written up to the restored checkpoint,
so a resumed run ends with exactly the rows of an uninterrupted one. TensorBoard files are append-only: after a
resume the steps between the checkpoint and the kill appear twice there (TensorBoard shows the newest).
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from cashmarl.io import atomic_write_text

# Columns that identify a row; everything else is a metric. "wall_time_s" is the only non-deterministic column.
INDEX_COLUMNS = ("update", "env_steps", "seed")
TIME_COLUMN = "wall_time_s"


def _fmt(value) -> str:
    if value is None:
        return ""
    value = float(value)
    if math.isnan(value):
        return "nan"
    return repr(value)


def _seed_mean(values) -> float:
    """Mean over seeds ignoring NaN; NaN (without numpy's "Mean of empty slice" warning) when every seed is NaN,
    e.g. a loss before the replay buffer first fills on a tiny run."""
    values = np.asarray(values, dtype=np.float64)
    finite = values[~np.isnan(values)]
    return float(finite.mean()) if finite.size else math.nan


class MetricsLogger:
    """Writes ``metrics.csv`` and (optionally) TensorBoard / W&B.

    Args:
      csv_path: the CSV file.
      columns: metric column names (fixed for the file).
      tensorboard_dir: where to write TensorBoard events, or None.
      wandb_run: an initialised ``wandb`` run, or None.
      resume_update: if set, keep only existing rows with ``update <= resume_update`` and append after them;
        otherwise start a new file.
    """

    def __init__(
        self,
        csv_path: os.PathLike,
        columns: Sequence[str],
        tensorboard_dir: os.PathLike | None = None,
        wandb_run=None,
        resume_update: int | None = None,
    ):
        self.csv_path = Path(csv_path)
        self.columns = list(INDEX_COLUMNS) + list(columns) + [TIME_COLUMN]
        if resume_update is not None and self.csv_path.exists():
            self._truncate(resume_update)
        else:
            atomic_write_text(self.csv_path, ",".join(self.columns) + "\n")
        self._tb = None
        if tensorboard_dir is not None:
            from tensorboardX import SummaryWriter

            self._tb = SummaryWriter(str(tensorboard_dir))
        self._wandb = wandb_run

    def _truncate(self, resume_update: int) -> None:
        with open(self.csv_path, newline="") as handle:
            rows = list(csv.reader(handle))
        header, body = (rows[0], rows[1:]) if rows else (self.columns, [])
        if header != self.columns:
            raise ValueError(f"{self.csv_path} has different columns than this run writes; it belongs to another run")
        kept = [row for row in body if len(row) == len(header) and int(row[0]) <= resume_update]
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(kept)
        atomic_write_text(self.csv_path, buffer.getvalue())

    def log(self, update: int, env_steps: int, per_seed: Mapping[str, np.ndarray], wall_time_s: float) -> None:
        """Appends one row per seed. ``per_seed[name]`` is ``[num_seeds]``; missing columns are left empty."""
        num_seeds = len(next(iter(per_seed.values()))) if per_seed else 0
        with open(self.csv_path, "a", newline="") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            for seed in range(num_seeds):
                row = [update, env_steps, seed]
                row += [_fmt(per_seed[c][seed]) if c in per_seed else "" for c in self.columns[3:-1]]
                row.append(f"{wall_time_s:.3f}")
                writer.writerow(row)
            handle.flush()
            os.fsync(handle.fileno())
        means = {name: _seed_mean(v) for name, v in per_seed.items()}
        if self._tb is not None:
            for name, value in means.items():
                if math.isfinite(value):  # no point for a metric not measured yet (tensorboardX warns on NaN)
                    self._tb.add_scalar(name, value, env_steps)
            self._tb.flush()
        if self._wandb is not None:
            self._wandb.log({**means, "env_steps": env_steps}, step=env_steps)

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
        if self._wandb is not None:
            self._wandb.finish()


def read_metrics(csv_path: os.PathLike) -> list[dict[str, str]]:
    """All rows of a metrics CSV as dicts (strings), for tests and reports."""
    with open(csv_path, newline="") as handle:
        return list(csv.DictReader(handle))
