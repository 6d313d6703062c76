"""Orbax checkpoints of the complete training state, written atomically, restored with clear errors.

A checkpoint holds the whole per-seed training state pytree (parameters, target parameters, optimiser state, replay
buffer, RNG keys, update counter — whatever the algorithm's state contains) plus a JSON ``meta`` item with the update
counter, env steps and the resolved config. Orbax writes each checkpoint into a temporary folder and renames it when
complete, so a ``kill -9`` at any moment leaves either the previous checkpoints or a finished new one; unfinished
temporaries are ignored on restore.

Integrity: every checkpoint's ``meta`` carries a SHA-256 digest of each state leaf (parameters, optimiser state,
replay buffer, RNG keys — whatever the state holds) and of its config record. A restore recomputes them, so random
bytes written into a data file, a truncated or a missing file are refused in one line naming the checkpoint and
the damaged leaf, never loaded as silent garbage (orbax itself does not verify the bytes it reads). With
``fallback=True`` (``cashmarl train --resume``) a damaged newest checkpoint is set aside and the newest intact one is
restored, with a one-line warning. Checkpoints written before digests existed restore without this check.
"""

from __future__ import annotations

import hashlib
import json
import logging as _pylogging
import os
import shutil
import sys
from pathlib import Path
from typing import Any, Callable

import jax
import numpy as np
import orbax.checkpoint as ocp

from cashmarl.errors import quiet_libraries
from cashmarl.training import config as config_lib

CHECKSUM_ALGORITHM = "sha256"
DAMAGED_DIR = "damaged_checkpoints"
"""Sibling of the checkpoint folder where ``restore(fallback=True)`` moves damaged checkpoints (nothing is deleted)."""


class CheckpointError(ValueError):
    """A checkpoint is missing, corrupt or belongs to a different configuration (one-line message)."""


class DamagedCheckpointError(CheckpointError):
    """A checkpoint's files are unreadable, or what they hold does not match its digests."""


def _leaf_bytes(leaf: Any) -> tuple[str, bytes]:
    try:
        array = np.asarray(jax.device_get(leaf))
    except TypeError:  # typed PRNG keys
        array = np.asarray(jax.random.key_data(leaf))
    array = np.ascontiguousarray(array)
    return f"{array.dtype.str}{list(array.shape)}", array.tobytes()


def state_digests(state: Any) -> dict[str, str]:
    """``{leaf path: sha256 of dtype, shape and bytes}`` of every leaf of a state pytree."""
    digests = {}
    for path, leaf in jax.tree_util.tree_flatten_with_path(state)[0]:
        header, data = _leaf_bytes(leaf)
        digest = hashlib.new(CHECKSUM_ALGORITHM, header.encode())
        digest.update(data)
        digests[jax.tree_util.keystr(path)] = digest.hexdigest()
    return digests


def _config_digest(config: Any) -> str:
    return hashlib.new(CHECKSUM_ALGORITHM, json.dumps(config, sort_keys=True).encode()).hexdigest()


def _first_line(error: BaseException, limit: int = 160) -> str:
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text[:limit]}" if text else type(error).__name__


class Checkpointer:
    """Saves and restores training states in ``directory/<update>/``."""

    def __init__(self, directory: os.PathLike, keep: int = 2):
        self.directory = Path(directory).absolute()
        # Orbax logs every save at INFO through absl; keep the progress bar readable.
        _pylogging.getLogger("absl").setLevel(_pylogging.WARNING)
        options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=True, enable_async_checkpointing=False)
        with quiet_libraries():
            self._manager = ocp.CheckpointManager(self.directory, options=options, item_names=("state", "meta"))

    def latest_step(self) -> int | None:
        """Update counter of the newest complete checkpoint, or None."""
        return self._manager.latest_step()

    def all_steps(self) -> list[int]:
        """Update counters of every complete checkpoint, oldest first."""
        return sorted(int(step) for step in self._manager.all_steps())

    def save(self, update: int, state: Any, meta: dict) -> None:
        """Writes a checkpoint for ``update`` (synchronously; returns when it is complete on disk), with the digests
        of every state leaf and of ``meta["config"]`` added to its meta."""
        state = jax.device_get(state)
        meta = {**meta, "checksums": {"algorithm": CHECKSUM_ALGORITHM, "state": state_digests(state),
                                      "config": _config_digest(meta.get("config"))}}
        self._manager.save(
            update,
            args=ocp.args.Composite(state=ocp.args.StandardSave(state), meta=ocp.args.JsonSave(meta)),
            force=True,
        )
        self._manager.wait_until_finished()

    def restore(self, like_state: Any, config_dict: dict, update: int | None = None, fallback: bool = False,
                warn: Callable[[str], None] | None = None,
                complete: Callable[[dict], dict] | None = None) -> tuple[Any, dict]:
        """Restores the newest (or the given) checkpoint into the structure of ``like_state``, verifying it.

        Args:
          like_state: a state pytree with the right structure, shapes and dtypes (e.g. a freshly initialised one).
          config_dict: the run's resolved config as a dict; the checkpoint must have been written with the same,
            up to ``config.NON_RESULT_FIELDS`` (the checkpoint cadence and what a run logs).
          update: restore this checkpoint (no fallback); None = the newest.
          fallback: if the newest is damaged, move it to ``<run>/damaged_checkpoints/`` and try the next older one,
            reporting each with one line to ``warn``.
          warn: where fallback warnings go (default: stderr).
          complete: fills an older checkpoint's config record with the fields added since (at their defaults)
            before it is compared with ``config_dict``, so that a run written by an older cashmarl still loads.

        Raises:
          CheckpointError: no such checkpoint, or one written for another config.
          DamagedCheckpointError: a damaged checkpoint (without fallback), or no intact one (with fallback).
        """
        steps = self.all_steps()
        if update is not None:
            if update not in steps:
                available = ", ".join(map(str, steps)) or "none"
                raise CheckpointError(f"no checkpoint {update} in {self.directory}; available: {available}")
            return self._restore_step(update, like_state, config_dict, complete)
        if not steps:
            raise CheckpointError(f"no complete checkpoint in {self.directory}")
        if not fallback:
            return self._restore_step(steps[-1], like_state, config_dict, complete)
        warn = warn or (lambda message: print(message, file=sys.stderr))
        failures: list[DamagedCheckpointError] = []
        for step in reversed(steps):
            try:
                restored = self._restore_step(step, like_state, config_dict, complete)
            except DamagedCheckpointError as error:
                failures.append(error)
                continue
            for error in failures:
                warn(f"cashmarl: warning: {error}; set aside in {self.directory.parent / DAMAGED_DIR}, resuming "
                     f"from checkpoint {step} instead")
            for bad in steps[len(steps) - len(failures):]:
                self._set_aside(bad)
            return restored
        if len(failures) == 1:
            raise failures[0]
        raise DamagedCheckpointError(
            f"{failures[0]}; the older checkpoints ({', '.join(map(str, steps[:-1]))}) are corrupt too; start "
            "afresh with --overwrite"
        )

    def _restore_step(self, step: int, like_state: Any, config_dict: dict,
                      complete: Callable[[dict], dict] | None = None) -> tuple[Any, dict]:
        where = self.directory / str(step)
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, like_state)
        with quiet_libraries():
            try:
                meta = self._manager.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))["meta"]
            except Exception as error:  # orbax raises many types for damaged files
                raise DamagedCheckpointError(
                    f"checkpoint {where} is corrupt or unreadable ({_first_line(error)})"
                ) from None
        if not isinstance(meta, dict):
            raise DamagedCheckpointError(f"checkpoint {where} is corrupt: its meta is not a JSON object")
        checksums = meta.get("checksums")
        if checksums is not None and (not isinstance(checksums, dict)
                                      or checksums.get("config") != _config_digest(meta.get("config"))):
            raise DamagedCheckpointError(f"checkpoint {where} is corrupt: its meta does not match its checksum")
        saved_config = meta.get("config")

        def differing_fields(saved) -> list[str]:  # the cadence and what a run logs may change on resume
            if not isinstance(saved, dict):
                return ["layout"]
            return [key for key, _, _ in config_lib.result_differences(saved, config_dict)]

        differing = differing_fields(saved_config)
        if differing and complete is not None and isinstance(saved_config, dict):
            differing = differing_fields(complete(saved_config))
        if differing:
            raise CheckpointError(
                f"checkpoint {where} was written with a different config "
                f"(differs in: {', '.join(differing[:5]) or 'layout'})"
            )
        with quiet_libraries():
            try:
                restored = self._manager.restore(
                    step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract))
                )["state"]
            except Exception as error:
                raise DamagedCheckpointError(
                    f"checkpoint {where} is corrupt or does not match this run's state layout ({_first_line(error)})"
                ) from None
        if checksums is not None:
            expected = checksums.get("state") or {}
            actual = state_digests(restored)
            if set(expected) != set(actual):
                raise DamagedCheckpointError(f"checkpoint {where} does not match this run's state layout "
                                             f"({len(expected)} stored leaves, {len(actual)} expected)")
            bad = [path for path, digest in actual.items() if expected[path] != digest]
            if bad:
                raise DamagedCheckpointError(
                    f"checkpoint {where} is corrupt: {len(bad)} of {len(actual)} state arrays do not match their "
                    f"checksums (first: state{bad[0]})"
                )
        return restored, meta

    def _set_aside(self, step: int) -> None:
        """Moves checkpoint ``step`` to ``<run>/damaged_checkpoints/<step>`` (kept for inspection, out of the way of
        the resumed run, which writes that step anew)."""
        target_dir = self.directory.parent / DAMAGED_DIR
        target_dir.mkdir(exist_ok=True)
        target, suffix = target_dir / str(step), 1
        while target.exists():
            target, suffix = target_dir / f"{step}.{suffix}", suffix + 1
        shutil.move(str(self.directory / str(step)), str(target))
        self._manager.reload()

    def close(self) -> None:
        self._manager.close()
