"""Orbax checkpoints of the complete training state, written atomically, restored with clear errors.

A checkpoint holds the whole per-seed training state pytree (parameters, target parameters, optimiser state, replay
buffer, RNG keys, update counter — whatever the algorithm's state contains) plus a JSON ``meta`` item with the update
counter, env steps and the resolved config. Orbax writes each checkpoint into a temporary folder and renames it when
complete, so a ``kill -9`` at any moment leaves either the previous checkpoints or a finished new one; unfinished
temporaries are ignored on restore.
"""

from __future__ import annotations

import logging as _pylogging
import os
from pathlib import Path
from typing import Any

import jax
import orbax.checkpoint as ocp


class CheckpointError(ValueError):
    """A checkpoint is missing, corrupt or belongs to a different configuration (one-line message)."""


def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(data, dict):
        out = {}
        for key, value in data.items():
            out.update(_flatten(value, f"{prefix}{key}."))
        return out
    return {prefix[:-1]: data}


class Checkpointer:
    """Saves and restores training states in ``directory/<update>/``."""

    def __init__(self, directory: os.PathLike, keep: int = 2):
        self.directory = Path(directory).absolute()
        # Orbax logs every save at INFO through absl; keep the progress bar readable.
        _pylogging.getLogger("absl").setLevel(_pylogging.WARNING)
        options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=True, enable_async_checkpointing=False)
        self._manager = ocp.CheckpointManager(self.directory, options=options, item_names=("state", "meta"))

    def latest_step(self) -> int | None:
        """Update counter of the newest complete checkpoint, or None."""
        return self._manager.latest_step()

    def save(self, update: int, state: Any, meta: dict) -> None:
        """Writes a checkpoint for ``update`` (synchronously; returns when it is complete on disk)."""
        state = jax.device_get(state)
        self._manager.save(
            update,
            args=ocp.args.Composite(state=ocp.args.StandardSave(state), meta=ocp.args.JsonSave(meta)),
            force=True,
        )
        self._manager.wait_until_finished()

    def restore(self, like_state: Any, config_dict: dict, update: int | None = None) -> tuple[Any, dict]:
        """Restores the newest (or the given) checkpoint into the structure of ``like_state``.

        Args:
          like_state: a state pytree with the right structure, shapes and dtypes (e.g. a freshly initialised one).
          config_dict: the run's resolved config as a dict; the checkpoint must have been written with the same.

        Raises:
          CheckpointError: no checkpoint, a corrupt one, or one written for another config or state layout.
        """
        step = self.latest_step() if update is None else update
        if step is None:
            raise CheckpointError(f"no complete checkpoint in {self.directory}")
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, like_state)
        try:
            meta = self._manager.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))["meta"]
        except Exception as error:  # orbax raises many types for damaged files
            raise CheckpointError(
                f"checkpoint {self.directory / str(step)} is corrupt or unreadable ({type(error).__name__})"
            ) from None
        saved_config = meta.get("config") if isinstance(meta, dict) else None
        if saved_config != config_dict:
            saved, current = _flatten(saved_config or {}), _flatten(config_dict)
            differing = sorted(k for k in set(saved) | set(current) if saved.get(k) != current.get(k))
            raise CheckpointError(
                f"checkpoint {self.directory / str(step)} was written with a different config "
                f"(differs in: {', '.join(differing[:5]) or 'layout'})"
            )
        try:
            restored = self._manager.restore(
                step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract))
            )["state"]
        except Exception as error:
            raise CheckpointError(
                f"checkpoint {self.directory / str(step)} is corrupt or does not match this run's state layout "
                f"({type(error).__name__}: {str(error).splitlines()[0][:120] if str(error) else ''})"
            ) from None
        return restored, meta

    def close(self) -> None:
        self._manager.close()
