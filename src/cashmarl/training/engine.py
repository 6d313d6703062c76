"""The training engine shared by QMIX, MAPPO and DAgger: compiled chunks of updates, vmapped seeds, host in between.

An algorithm is anything with the :class:`Algorithm` protocol: a per-seed ``init`` (host side), a pure ``update``
and a pure ``evaluate``. :func:`run` stacks the seeds' states, compiles **one** chunk program
``scan(vmap_over_seeds(update), length=chunk_updates)`` and loops over chunks on the host; between chunks it updates
the progress bar, evaluates greedily on training (ID) and test (OOD) teams every ``run.eval_interval`` env steps,
writes ``metrics.csv``/TensorBoard and checkpoints. A killed run resumes from its newest checkpoint and ends with
exactly the metrics of an uninterrupted run (same programs, same chunk boundaries, RNG keys in the state).

Seeds ``0..S-1`` are split into groups of ``run.seeds_per_program`` that share the compiled program and run in lock
step; each group's seed axis is sharded over the local devices when it divides evenly.

``make_train(config)`` gives the PureJaxRL-style ``train(rng)`` for one seed in-process (no host loop, no eval).

References:
  PureJaxRL (``make_train(config) -> train(rng)``, seeds as a vmap axis); policies_and_algorithms.md §8.6, §13.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from cashmarl.io import atomic_write_text
from cashmarl.training import config as config_lib
from cashmarl.training import rundir as rundir_lib
from cashmarl.training.checkpoint import Checkpointer
from cashmarl.training.logging import MetricsLogger
from cashmarl.training.rollout import Policy

# Folded into a seed's key for its evaluation stream, so evaluations never consume the training RNG (evaluating more
# or less often leaves training unchanged).
_EVAL_STREAM = 0x5EED_E7A1


class Algorithm(Protocol):
    """What the engine needs from an algorithm (QMIX, MAPPO, DAgger).

    Attributes:
      env_steps_per_update: env transitions one ``update`` collects (e.g. QMIX: 8 envs × 50 steps = 400).
    """

    env_steps_per_update: int

    def init(self, key: jax.Array, seed: int) -> Any:
        """A fresh training state for seed number ``seed`` (its PRNG ``key``). Runs on the host, never under ``vmap`` (orthogonal initialisers use
        QR, and a batched QR inside ``jit(vmap)`` deadlocks jaxlib 0.10.2 on CPU)."""

    def update(self, train_state: Any) -> tuple[Any, dict[str, jax.Array]]:
        """One update (collect + learn) of one seed; pure, jit- and vmap-able. Metrics are scalars."""

    def evaluate(self, train_state: Any, key: jax.Array) -> dict[str, jax.Array]:
        """Greedy evaluation of one seed (``eval_id/*``, ``eval_ood/*`` scalars); pure, jit- and vmap-able."""

    def policy(self) -> tuple[Callable[[Any], Any], Policy]:
        """``(params_of(train_state), greedy Policy)`` for rolling out the trained policy elsewhere."""


@dataclass
class RunResult:
    """What :func:`run` returns.

    Attributes:
      states: the final training state of every seed group (leading seed axis per group).
      final_eval: the final evaluation (per seed and mean ± std), as written to final_eval.json.
      updates_done: updates completed.
      rows: every logged row (dicts of per-seed numpy arrays), in order.
      compile_s: seconds spent compiling the chunk program(s).
      run_dir: the run folder, if any.
      stopped_early: True when ``stop_after_chunks`` cut the run (simulated kill).
      already_finished: True when :func:`resume` found the run finished and did nothing (``final_eval`` is the
        folder's ``final_eval.json``; ``states`` is empty).
    """

    states: list
    final_eval: dict | None
    updates_done: int
    rows: list = field(default_factory=list)
    compile_s: float = 0.0
    run_dir: Path | None = None
    stopped_early: bool = False
    already_finished: bool = False


def build_algorithm(config: config_lib.TrainConfig) -> Algorithm:
    """The registered algorithm of ``config.algo``, built for ``config``."""
    return config_lib.algorithm_entry(config.algo).build(config)


def num_updates_for(config: config_lib.TrainConfig, algorithm: Algorithm) -> int:
    """Updates needed to cover ``run.total_timesteps`` env transitions (rounded up)."""
    return max(1, math.ceil(config.run.total_timesteps / algorithm.env_steps_per_update))


def make_train(config: config_lib.TrainConfig, algorithm: Algorithm | None = None) -> Callable:
    """PureJaxRL-style ``train(rng) -> {"train_state", "metrics"}`` for one seed, fully compiled.

    The whole update loop is one ``lax.scan``; ``metrics[name]`` is ``[num_updates]``. Do not ``vmap`` ``train``
    over seeds (it runs ``algorithm.init``, see :class:`Algorithm`); :func:`run` is the multi-seed path.
    """
    algorithm = algorithm or build_algorithm(config)
    num_updates = num_updates_for(config, algorithm)

    @jax.jit
    def _loop(state):
        return jax.lax.scan(lambda s, _: algorithm.update(s), state, None, length=num_updates)

    def train(rng):
        state = algorithm.init(rng, 0)
        state, metrics = _loop(state)
        return {"train_state": state, "metrics": metrics}

    return train


def seed_keys(base_seed: int, num_seeds: int) -> list[jax.Array]:
    """Seed i's key = fold_in(PRNGKey(base_seed), i): independent of how seeds are grouped into programs."""
    base = jax.random.PRNGKey(base_seed)
    return [jax.random.fold_in(base, i) for i in range(num_seeds)]


def _stack(trees: list) -> Any:
    return jax.tree.map(lambda *xs: jnp.stack(xs), *trees)


def _seed_sharding(group_size: int, enabled: bool):
    devices = jax.local_devices()
    if not enabled or len(devices) < 2 or group_size % len(devices) != 0:
        return None
    mesh = jax.sharding.Mesh(np.array(devices), ("seed",))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("seed"))


def _chunk_program(algorithm: Algorithm, length: int) -> Callable:
    """``chunk(states[P]) -> (states[P], metrics[length, P])``: ``length`` vmapped updates in one scan."""
    vmapped_update = jax.vmap(algorithm.update)

    def chunk(states):
        return jax.lax.scan(lambda s, _: vmapped_update(s), states, None, length=length)

    # Donating the states lets XLA update the replay buffer in place instead of copying it every chunk.
    return jax.jit(chunk, donate_argnums=0)


def _shape_of_one_state(algorithm: Algorithm, key: jax.Array) -> Any:
    """Shapes and dtypes of seed 0's state (``jax.eval_shape`` of ``init``: nothing runs or compiles), or None when
    ``init`` cannot be traced (host-side code, e.g. DAgger's expert data collection)."""
    try:
        return jax.eval_shape(lambda k: algorithm.init(k, 0), key)
    except Exception:  # noqa: BLE001 - any tracing failure means: initialise for real instead
        return None


def _summary(per_seed: dict[str, np.ndarray]) -> dict:
    out = {}
    for name, values in per_seed.items():
        values = np.asarray(values, dtype=np.float64)
        out[name] = {
            "mean": float(np.mean(values)),
            "std": float(np.std(values, ddof=1)) if values.size > 1 else 0.0,  # pandas ddof=1, as the paper tables
            "per_seed": [float(v) for v in values],
        }
    return out


class _Progress:
    def __init__(self, enabled: bool, total_steps: int, initial: int, num_seeds: int):
        self._bar = None
        self.num_seeds = num_seeds
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(
                total=total_steps, initial=initial, unit="step", unit_scale=True, dynamic_ncols=True,
                file=sys.stderr, desc="train", smoothing=0.3,
            )
        self._postfix: dict[str, str] = {}

    def update(self, steps: int, steps_per_s_all_seeds: float, evaluation: dict | None) -> None:
        if self._bar is None:
            return
        self._postfix["env-steps/s"] = f"{steps_per_s_all_seeds:,.0f}"
        if evaluation:
            for key, label in (("eval_id/success", "ID"), ("eval_ood/success", "OOD")):
                if key in evaluation:
                    self._postfix[label] = f"{float(np.mean(evaluation[key])):.2f}"
        self._bar.set_postfix(self._postfix, refresh=False)
        self._bar.update(steps)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def run(
    algorithm: Algorithm,
    config: config_lib.TrainConfig,
    run_dir: str | Path | None = None,
    resume: bool = False,
    stop_after_chunks: int | None = None,
    overwrite: bool = False,
    log: Callable[[str], None] | None = None,
    on_start: Callable[[int], None] | None = None,
) -> RunResult:
    """Trains ``config.run.num_seeds`` seeds of ``algorithm``; see the module docstring.

    Args:
      algorithm: the built algorithm (:func:`build_algorithm`).
      config: the resolved config (written to ``run_dir/config.yaml``).
      run_dir: the run folder; None trains in memory only (no files, no checkpoints).
      resume: continue from ``run_dir``'s newest checkpoint (the folder's config must equal ``config``).
      stop_after_chunks: stop after this many chunks of *this call* without the final evaluation (tests use it to
        simulate a kill).
      overwrite: start afresh in a folder that already holds a run.
      log: where to print one-line notes (compile time, resume point); default stderr when progress is on.
        Warnings (a rounded-up budget, a damaged checkpoint skipped on resume) go here too, or to stderr.
      on_start: called with the env steps the run will train once every check has passed and before any file is
        written (the CLI prints its banner there, so a rejected command prints only its error line).

    Returns:
      :class:`RunResult`.
    """
    rc = config.run
    # `note`: warnings the user must see whatever the progress setting; `log`: progress notes.
    note = log if log is not None else (lambda message: print(message, file=sys.stderr))
    if log is None:
        log = note if rc.progress else (lambda message: None)
    steps_per_update = int(algorithm.env_steps_per_update)
    num_updates = num_updates_for(config, algorithm)
    eval_every = max(1, rc.eval_interval // steps_per_update) if rc.eval_interval else None
    chunk_updates = rc.chunk_updates or (eval_every or min(num_updates, 100))
    chunk_updates = min(chunk_updates, num_updates)
    checkpoint_every = max(1, rc.checkpoint_interval // steps_per_update) if rc.checkpoint_interval else None

    num_seeds = rc.num_seeds
    group_size = rc.seeds_per_program or num_seeds
    groups = [list(range(start, min(start + group_size, num_seeds))) for start in range(0, num_seeds, group_size)]
    keys = seed_keys(rc.seed, num_seeds)
    eval_keys = [jax.random.fold_in(k, _EVAL_STREAM) for k in keys]

    # --- everything that can be wrong with the request, before any file is written or anything is compiled
    run_paths = None
    checkpointer = None
    config_dict = {"algo": config.algo, **config_lib.to_dict(config)}
    # What a checkpoint must agree on: everything except how the run is displayed.
    checkpoint_config = {**config_dict, "run": {k: v for k, v in config_dict["run"].items() if k != "progress"}}
    if run_dir is not None:
        if resume:
            run_paths = rundir_lib.RunDir(Path(run_dir))
            if not run_paths.config_path.exists():
                raise ValueError(f"{run_dir} is not a run folder (no config.yaml)")
        else:
            rundir_lib.check_can_create(run_dir, overwrite=overwrite)
    elif resume:
        raise ValueError("resume needs a run folder")
    # Metric columns from shapes: traced, not compiled, and before any state is initialised where init traces.
    shape_state, states = _shape_of_one_state(algorithm, keys[0]), None
    if shape_state is None:  # init runs host code: initialise for real (needed anyway) and read the shapes there
        states = [_stack([algorithm.init(keys[i], i) for i in group]) for group in groups]
        shape_state = jax.tree.map(lambda x: x[0], states[0])
    train_names = sorted(jax.eval_shape(algorithm.update, shape_state)[1])
    eval_names = sorted(jax.eval_shape(algorithm.evaluate, shape_state, eval_keys[0]))
    if rc.stop_metric and rc.stop_metric not in eval_names:
        raise ValueError(f"run.stop_metric={rc.stop_metric!r} is not an evaluation metric of {config.algo} on "
                         f"{config.task.name}; allowed: {', '.join(eval_names)}")
    if num_updates * steps_per_update != rc.total_timesteps and not resume:
        note(f"note: run.total_timesteps={rc.total_timesteps:,} is not a whole number of updates of "
             f"{steps_per_update:,} env steps; training {num_updates * steps_per_update:,} env steps "
             f"({num_updates:,} update{'s' if num_updates != 1 else ''})")
    if on_start is not None:
        on_start(num_updates * steps_per_update)

    # --- run folder, initial states (host, per seed), checkpoint restore
    if run_dir is not None:
        if not resume:
            run_paths = rundir_lib.create(run_dir, config, overwrite=overwrite)
        checkpointer = Checkpointer(run_paths.checkpoint_dir, keep=rc.keep_checkpoints)

    if states is None:
        states = [_stack([algorithm.init(keys[i], i) for i in group]) for group in groups]
    updates_done = 0
    if resume and checkpointer.latest_step() is None:
        # Killed before the first checkpoint: starting over reproduces the uninterrupted run exactly.
        log(f"{run_dir} has no checkpoint yet; starting it from the beginning")
        resume = False
    if resume:
        states, meta = checkpointer.restore(states, checkpoint_config, fallback=True, warn=note)
        updates_done = int(meta["update"])
        log(f"resuming {run_dir} at update {updates_done} ({updates_done * steps_per_update:,} env steps)")

    shardings = [_seed_sharding(len(g), rc.shard_seeds) for g in groups]
    states = [jax.device_put(s, sh) if sh is not None else s for s, sh in zip(states, shardings)]

    # Compiled programs live on the algorithm object, so repeated runs of one algorithm (tests, benchmarks, a
    # resume in the same process) compile once.
    programs: dict = algorithm.__dict__.setdefault("_engine_programs", {})
    if "evaluate" not in programs:
        programs["evaluate"] = jax.jit(jax.vmap(algorithm.evaluate))
    evaluate_seeds = programs["evaluate"]

    logger = None
    if run_paths is not None:
        wandb_run = None
        if rc.wandb:
            try:
                import wandb
            except ImportError:
                raise ValueError("run.wandb=true needs the optional 'wandb' package (pip install cashmarl[wandb])")
            wandb_run = wandb.init(project=rc.wandb_project, name=run_paths.root.name, config=config_dict,
                                   resume="allow")
        logger = MetricsLogger(
            run_paths.metrics_path,
            [f"train/{n}" for n in train_names] + eval_names,
            tensorboard_dir=run_paths.tensorboard_dir if rc.tensorboard else None,
            wandb_run=wandb_run,
            resume_update=updates_done if resume else None,
        )

    rows: list[dict] = []
    start_time = time.perf_counter()

    def do_eval(update: int) -> dict[str, np.ndarray]:
        per_seed: dict[str, list] = {n: [] for n in eval_names}
        for group, state in zip(groups, states):
            group_keys = jnp.stack([jax.random.fold_in(eval_keys[i], update) for i in group])
            result = jax.device_get(evaluate_seeds(state, group_keys))
            for name in eval_names:
                per_seed[name].extend(np.asarray(result[name]).reshape(-1).tolist())
        return {n: np.asarray(v) for n, v in per_seed.items()}

    def write_row(update: int, train: dict | None, evaluation: dict | None) -> None:
        row = {}
        if train:
            row.update({f"train/{k}": v for k, v in train.items()})
        if evaluation:
            row.update(evaluation)
        rows.append({"update": update, "env_steps": update * steps_per_update, **row})
        if logger is not None:
            logger.log(update, update * steps_per_update, row, time.perf_counter() - start_time)

    def save_checkpoint(update: int) -> None:
        if checkpointer is None:
            return
        meta = {"update": update, "env_steps": update * steps_per_update, "config": checkpoint_config}
        checkpointer.save(update, states, meta)

    last_eval: dict | None = None
    if updates_done == 0:
        last_eval = do_eval(0)
        write_row(0, None, last_eval)

    progress = _Progress(rc.progress, num_updates * steps_per_update, updates_done * steps_per_update, num_seeds)
    compile_s = 0.0
    chunks_run = 0
    stopped_early = False
    reached_target = False
    hit_time_limit = False
    try:
        while updates_done < num_updates:
            if stop_after_chunks is not None and chunks_run >= stop_after_chunks:
                stopped_early = True
                break
            length = min(chunk_updates, num_updates - updates_done)
            chunk_start, compile_before = time.perf_counter(), compile_s
            metrics_per_group = []
            for index, state in enumerate(states):
                sharding = shardings[index]
                program_key = ("chunk", length, len(groups[index]), None if sharding is None else len(jax.devices()))
                if program_key not in programs:
                    t0 = time.perf_counter()
                    programs[program_key] = _chunk_program(algorithm, length).lower(state).compile()
                    compile_s += time.perf_counter() - t0
                    log(f"compiled a {length}-update chunk for {len(groups[index])} seed(s) in "
                        f"{time.perf_counter() - t0:.1f} s")
                states[index], metrics = programs[program_key](state)
                metrics_per_group.append(metrics)
            metrics_per_group = jax.device_get(metrics_per_group)
            chunk_seconds = time.perf_counter() - chunk_start - (compile_s - compile_before)
            updates_done += length
            chunks_run += 1

            # Per-seed training metrics: means over the chunk's updates (NaN-aware: e.g. a loss before replay warms up).
            train = {}
            for name in train_names:
                per_group = [np.asarray(m[name], dtype=np.float64) for m in metrics_per_group]
                stacked = np.concatenate(per_group, axis=1)  # [length, S]
                with np.errstate(all="ignore"):
                    finite = np.isfinite(stacked)
                    counts = finite.sum(axis=0)
                    sums = np.where(finite, stacked, 0.0).sum(axis=0)
                    train[name] = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)

            is_last = updates_done >= num_updates
            out_of_time = bool(rc.time_limit_s) and time.perf_counter() - start_time >= rc.time_limit_s
            evaluation = None
            crossed = lambda every: every is not None and (updates_done // every) > ((updates_done - length) // every)
            if is_last or out_of_time or crossed(eval_every):
                evaluation = do_eval(updates_done)
                last_eval = evaluation
            write_row(updates_done, train, evaluation)
            checkpointed = is_last or out_of_time or crossed(checkpoint_every)
            if checkpointed:
                save_checkpoint(updates_done)
            steps_per_s = length * steps_per_update * num_seeds / max(chunk_seconds, 1e-9)
            progress.update(length * steps_per_update, steps_per_s, evaluation)
            stop_value = (float(np.mean(evaluation[rc.stop_metric]))
                          if evaluation is not None and rc.stop_metric else None)
            if stop_value is not None and stop_value >= rc.stop_at:
                if not checkpointed:
                    save_checkpoint(updates_done)  # the stopped run's policy, for cashmarl eval / render
                if not is_last:
                    log(f"stopping at {updates_done * steps_per_update:,} env steps: mean {rc.stop_metric} "
                        f"{stop_value:.3f} >= run.stop_at={rc.stop_at}")
                reached_target = True
                break
            if out_of_time and not is_last:
                log(f"stopping at {updates_done * steps_per_update:,} env steps: run.time_limit_s={rc.time_limit_s:g} "
                    "reached")
                hit_time_limit = True
                break
    finally:
        progress.close()
        if logger is not None:
            logger.close()

    if not stopped_early and last_eval is None:
        last_eval = do_eval(updates_done)  # resumed a finished run: same keys, same numbers as its last eval
    final_eval = None
    if not stopped_early:
        final_eval = {
            "algo": config.algo,
            "task": config.task.name,
            "architecture": config.network.architecture,
            "num_seeds": num_seeds,
            "update": updates_done,
            "env_steps": updates_done * steps_per_update,
            "eval_episodes": rc.eval_episodes,
            "reached_stop_at": reached_target if rc.stop_metric else None,
            "hit_time_limit": hit_time_limit,
            "wall_s": time.perf_counter() - start_time,
            "metrics": _summary(last_eval),
        }
        if run_paths is not None:
            atomic_write_text(run_paths.final_eval_path, json.dumps(final_eval, indent=2) + "\n")
    if checkpointer is not None:
        checkpointer.close()
    return RunResult(
        states=states,
        final_eval=final_eval,
        updates_done=updates_done,
        rows=rows,
        compile_s=compile_s,
        run_dir=run_paths.root if run_paths is not None else None,
        stopped_early=stopped_early,
    )


def train_from_config(
    config: config_lib.TrainConfig, run_dir: str | Path | None = None, **kwargs
) -> RunResult:
    """Builds the algorithm of ``config`` and runs it (what ``cashmarl train`` does)."""
    return run(build_algorithm(config), config, run_dir=run_dir, **kwargs)


def resume(run_dir: str | Path, progress: bool | None = None, **kwargs) -> RunResult:
    """Continues the run in ``run_dir`` from its newest checkpoint (``cashmarl train --resume``).

    ``progress`` overrides ``run.progress`` (display only; everything else comes from the folder's config.yaml).
    A finished run (see :func:`finished_eval`) is left as it is: the result has ``already_finished=True``.
    """
    run_paths, config = rundir_lib.open_existing(run_dir)
    finished = finished_eval(run_paths, config)
    if finished is not None:
        return RunResult(states=[], final_eval=finished, updates_done=int(finished.get("update", 0)),
                         run_dir=run_paths.root, already_finished=True)
    if progress is not None:
        config = config_lib.apply_overrides(config, {"run": {"progress": progress}})
    return run(build_algorithm(config), config, run_dir=run_dir, resume=True, **kwargs)


def finished_eval(run_paths: rundir_lib.RunDir, config: config_lib.TrainConfig) -> dict | None:
    """The run's ``final_eval.json`` if the run is finished — it trained its whole budget — else None.

    A run stopped early by ``run.stop_metric`` has a final evaluation but not its whole budget: resuming it trains
    on. An unreadable ``final_eval.json`` counts as absent (resuming re-evaluates the last checkpoint and rewrites it).
    """
    try:
        final = json.loads(run_paths.final_eval_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(final, dict) or not isinstance(final.get("env_steps"), int):
        return None
    return final if final["env_steps"] >= config.run.total_timesteps else None
