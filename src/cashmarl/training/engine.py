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
  PureJaxRL (``make_train(config) -> train(rng)``, seeds as a vmap axis); docs/training.md (the engine).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from cashmarl.io import atomic_write_text, source_revision
from cashmarl.training import config as config_lib
from cashmarl.training import rundir as rundir_lib
from cashmarl.training import seeding
from cashmarl.training.checkpoint import Checkpointer
from cashmarl.training.logging import MetricsLogger
from cashmarl.training.rollout import Policy

class Algorithm(Protocol):
    """What the engine, evaluation and rendering need from an algorithm (QMIX, MAPPO, DAgger): one protocol.

    Attributes:
      config: the resolved :class:`~cashmarl.training.config.TrainConfig` it was built for (its own section is
        ``config.algorithm``).
      env_steps_per_update: env transitions one ``update`` collects (e.g. QMIX: 8 envs × 50 steps = 400).
      agent_network: the :class:`~cashmarl.networks.agents.AgentNetwork` that acts (QMIX's Q network, MAPPO's
        actor, DAgger's learner).
      programs: a :class:`ProgramCache` for the engine's compiled programs of this algorithm object.
    """

    config: config_lib.TrainConfig
    env_steps_per_update: int
    agent_network: Any
    programs: "ProgramCache"

    @classmethod
    def build(cls, config: config_lib.TrainConfig) -> "Algorithm":
        """The algorithm for a validated config (what ``register_algorithm(AlgorithmEntry(build=...))`` gets)."""

    def init(self, key: jax.Array, seed: int) -> Any:
        """A fresh training state for seed number ``seed`` (its PRNG ``key``). Runs on the host, never under
        ``vmap`` (orthogonal initialisers use QR, and a batched QR inside ``jit(vmap)`` deadlocks jaxlib 0.10.2 on
        CPU)."""

    def update(self, train_state: Any) -> tuple[Any, dict[str, jax.Array]]:
        """One update (collect + learn) of one seed; pure, jit- and vmap-able. Metrics are scalars."""

    def evaluate(self, train_state: Any, key: jax.Array) -> dict[str, jax.Array]:
        """Greedy evaluation of one seed (``eval_id/*``, ``eval_ood/*`` scalars); pure, jit- and vmap-able."""

    def policy(self) -> tuple[Callable[[Any], Any], Policy]:
        """``(params_of(train_state), greedy Policy)`` for rolling out the trained policy elsewhere."""

    def team(self, train_state: Any) -> jax.Array | None:
        """The seed's fixed training team ``[N, m]`` (``task.team_sampling="fixed-per-seed"``), else None."""


class ProgramCache:
    """Compiled programs of one algorithm object, by key (chunk length, seeds, devices; the evaluation program), so
    repeated runs of one algorithm (tests, benchmarks, a resume in the same process) compile once."""

    def __init__(self):
        self._programs: dict = {}

    def get(self, key, build: Callable[[], Any]):
        """The program stored under ``key``, built with ``build()`` on first use."""
        if key not in self._programs:
            self._programs[key] = build()
        return self._programs[key]

    def __contains__(self, key) -> bool:
        return key in self._programs

    def __len__(self) -> int:
        return len(self._programs)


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


seed_keys = seeding.seed_keys


def seed_groups(run_config: config_lib.RunConfig) -> list[list[int]]:
    """Seeds ``0..S-1`` in groups of ``run.seeds_per_program`` (0 = one group): the seeds that share a compiled
    program, and the layout of a checkpoint's states (one stacked state per group)."""
    size = run_config.seeds_per_program or run_config.num_seeds
    return [list(range(start, min(start + size, run_config.num_seeds)))
            for start in range(0, run_config.num_seeds, size)]


def checkpoint_config(config: config_lib.TrainConfig) -> dict:
    """The config record a checkpoint stores and demands on restore: the resolved config with its algorithm name,
    without ``run.progress`` (display only)."""
    record = {"algo": config.algo, **config_lib.to_dict(config)}
    return {**record, "run": {k: v for k, v in record["run"].items() if k != "progress"}}


def completed_checkpoint_config(record: dict) -> dict:
    """An older checkpoint's config record (:func:`checkpoint_config`) with the fields added to cashmarl since, at
    their defaults (a new option's default keeps the old behaviour); the record as it was if it no longer parses."""
    try:
        return checkpoint_config(config_lib.from_dict(record))
    except (ValueError, TypeError, KeyError):
        return record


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


# XLA's CPU backend runs LLVM at -O2 by default; -O1 compiles a training chunk ~20% faster and gives the same numbers
# to float tolerance (multiply-adds may contract differently; tests/test_optimisation_equivalence.py). On this
# project's 2-core CPU, back to back: MAPPO CASH 13.9k ->
# 14.8k env-steps/s (compile 7.7-8.3 -> 6.5-6.6 s), QMIX CASH 11.3-11.4k either way (7.1-7.5 -> 6.5 s), MAPPO
# RNN-EXP 7.2k -> 6.9k (5.6-6.1 -> 4.8-5.3 s); issue 16, docs/networks.md "Performance notes".
CPU_COMPILER_OPTIONS = {"xla_backend_optimization_level": 1}


def compiler_options() -> dict:
    """The XLA options training programs are compiled with on this backend: :data:`CPU_COMPILER_OPTIONS` on CPU,
    less any option the environment's ``XLA_FLAGS`` sets (``--xla_backend_optimization_level=0`` there wins, as
    the test suite uses it)."""
    if jax.default_backend() != "cpu":
        return {}
    flags = os.environ.get("XLA_FLAGS", "")
    return {name: value for name, value in CPU_COMPILER_OPTIONS.items() if f"--{name}=" not in flags}


def jit_host(fn: Callable, **jit_options) -> Callable:
    """``jax.jit(fn, **jit_options)`` compiled with :func:`compiler_options`, for an algorithm's host-side programs
    that run once per seed (``init``): they compile up to 2x faster at -O1 and give the same numbers bit for bit
    (tests/test_optimisation_equivalence.py); a parameter init run op by op instead compiles every primitive on its
    own, none of them big enough for the persistent compilation cache."""
    return jax.jit(fn, compiler_options=compiler_options(), **jit_options)


def compile_chunk(algorithm: Algorithm, length: int, states):
    """The compiled :func:`_chunk_program` for ``states`` (stacked over seeds), with :func:`compiler_options`."""
    return _chunk_program(algorithm, length).lower(states).compile(compiler_options())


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


class Selection:
    """``run.select_metric``: per seed, the policy (``algorithm.policy()`` params) of its best evaluation so far, that
    evaluation's metrics and its update. Ties go to the later evaluation; a NaN score never beats a number."""

    def __init__(self, metrics: list[str], algorithm: Algorithm, groups: list[list[int]], states: list):
        self.metrics, self.groups = metrics, groups
        params_of, _ = algorithm.policy()
        self.params_of = algorithm.programs.get("selection_params", lambda: jax.jit(jax.vmap(params_of)))
        self.params = [self.params_of(state) for state in states]
        num_seeds = sum(len(group) for group in groups)
        self.score = np.full(num_seeds, -np.inf)
        self.update = np.full(num_seeds, -1, dtype=np.int64)
        self.evaluation: dict[str, np.ndarray] = {}

    def consider(self, update: int, evaluation: dict[str, np.ndarray], states: list) -> None:
        score = np.mean([np.asarray(evaluation[name], np.float64) for name in self.metrics], axis=0)
        score = np.where(np.isnan(score), -np.inf, score)
        better = score >= self.score
        if not better.any():
            return
        for index, (group, state) in enumerate(zip(self.groups, states)):
            mask = better[group]
            if mask.any():
                self.params[index] = jax.tree.map(
                    lambda new, old: jnp.where(jnp.asarray(mask).reshape((-1,) + (1,) * (new.ndim - 1)), new, old),
                    self.params_of(state), self.params[index])
        self.score = np.where(better, score, self.score)
        self.update = np.where(better, update, self.update)
        self.evaluation = {name: np.where(better, np.asarray(values), self.evaluation.get(name, np.asarray(values)))
                           for name, values in evaluation.items()}

    def meta(self) -> dict:
        return {"metrics": self.metrics, "score": self.score.tolist(), "update": self.update.tolist(),
                "evaluation": {name: np.asarray(v).tolist() for name, v in self.evaluation.items()}}

    def restore(self, params: list, meta: dict) -> None:
        self.params = params
        self.score = np.asarray(meta["score"], np.float64)
        self.update = np.asarray(meta["update"], np.int64)
        self.evaluation = {name: np.asarray(v) for name, v in meta["evaluation"].items()}


def checkpoint_item(config: config_lib.TrainConfig, states: list, selected_params: list | None) -> Any:
    """What a checkpoint's ``state`` item holds: the seed groups' training states, plus (with ``run.select_metric``)
    the selected policies' params under ``"selected"``."""
    if not config_lib.select_metrics(config.run):
        return states
    return {"train": states, "selected": selected_params}


def selected_params_like(algorithm: Algorithm, state_likes: list) -> list:
    """Shapes of the selected params of each group (for restoring a checkpoint with a selection)."""
    params_of, _ = algorithm.policy()
    return [jax.eval_shape(jax.vmap(params_of), like) for like in state_likes]


def _progress_labels(num_seeds: int) -> tuple[str, str]:
    """``(bar description, postfix rate label)``: with several seeds the bar counts each seed's env steps (each runs
    the whole budget) and the postfix rate every seed's (what train_throughput reports)."""
    if num_seeds == 1:
        return "train", "env-steps/s"
    return f"train ({num_seeds} seeds, steps per seed)", "env-steps/s, all seeds"


class _Progress:
    def __init__(self, enabled: bool, total_steps: int, initial: int, num_seeds: int):
        self._bar = None
        self.num_seeds = num_seeds
        description, self._rate_label = _progress_labels(num_seeds)
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(
                total=total_steps, initial=initial, unit="step", unit_scale=True, dynamic_ncols=True,
                file=sys.stderr, desc=description, smoothing=0.3,
            )
        self._postfix: dict[str, str] = {}

    def update(self, steps: int, steps_per_s_all_seeds: float, evaluation: dict | None) -> None:
        if self._bar is None:
            return
        self._postfix[self._rate_label] = f"{steps_per_s_all_seeds:,.0f}"
        if evaluation:
            for key, label in (("eval_id/success", "ID"), ("eval_ood/success", "OOD")):
                if key in evaluation:
                    self._postfix[label] = f"{float(np.mean(evaluation[key])):.2f}"
        self._bar.set_postfix(self._postfix, refresh=False)
        self._bar.update(steps)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


@dataclass(frozen=True)
class _Schedule:
    """When things happen, in updates: the budget, chunk length, evaluation and checkpoint intervals."""

    steps_per_update: int
    num_updates: int
    chunk_updates: int
    eval_every: int | None
    checkpoint_every: int | None

    @classmethod
    def of(cls, config: config_lib.TrainConfig, algorithm: Algorithm) -> "_Schedule":
        rc = config.run
        steps_per_update = int(algorithm.env_steps_per_update)
        num_updates = num_updates_for(config, algorithm)
        eval_every = max(1, rc.eval_interval // steps_per_update) if rc.eval_interval else None
        chunk_updates = min(rc.chunk_updates or (eval_every or min(num_updates, 100)), num_updates)
        checkpoint_every = max(1, rc.checkpoint_interval // steps_per_update) if rc.checkpoint_interval else None
        return cls(steps_per_update, num_updates, chunk_updates, eval_every, checkpoint_every)

    @staticmethod
    def crossed(every: int | None, done: int, length: int) -> bool:
        """Did the chunk of ``length`` updates ending at ``done`` cross a multiple of ``every``?"""
        return every is not None and (done // every) > ((done - length) // every)


def _check_run_folder(run_dir, resume: bool, overwrite: bool) -> rundir_lib.RunDir | None:
    """The run folder to resume (checked to be one), else None; for a new run, checks that ``run_dir`` can be
    created. Writes nothing."""
    if run_dir is None:
        if resume:
            raise ValueError("resume needs a run folder")
        return None
    if resume:
        run_paths = rundir_lib.RunDir(Path(run_dir))
        if not run_paths.config_path.exists():
            raise ValueError(f"{run_dir} is not a run folder (no config.yaml)")
        return run_paths
    rundir_lib.check_can_create(run_dir, overwrite=overwrite)
    return None


def _open_run_folder(run_dir, run_paths, config: config_lib.TrainConfig, overwrite: bool):
    """``(RunDir | None, Checkpointer | None)``: the run folder (``run_paths`` to resume, or created now)."""
    if run_dir is None:
        return None, None
    if run_paths is None:
        run_paths = rundir_lib.create(run_dir, config, overwrite=overwrite)
    return run_paths, Checkpointer(run_paths.checkpoint_dir, keep=config.run.keep_checkpoints)


def _shape_of_one_state(algorithm: Algorithm, key: jax.Array) -> Any:
    """Shapes and dtypes of seed 0's state (``jax.eval_shape`` of ``init``: nothing runs or compiles), or None when
    ``init`` cannot be traced (host-side code, e.g. DAgger's expert data collection)."""
    try:
        return jax.eval_shape(lambda k: algorithm.init(k, 0), key)
    except Exception:  # noqa: BLE001 - any tracing failure means: initialise for real instead
        return None


def _fresh_states(algorithm: Algorithm, groups, keys) -> list:
    """Every group's fresh state (host, per seed, stacked)."""
    return [_stack([algorithm.init(keys[i], i) for i in group]) for group in groups]


def _metric_names(algorithm: Algorithm, groups, keys) -> tuple[list[str], list[str], list | None]:
    """``(training metric names, evaluation metric names, fresh states or None)`` from shapes: traced, not compiled,
    and before any state is initialised where ``init`` traces (else the states initialised to read them)."""
    shape_state, states = _shape_of_one_state(algorithm, keys[0]), None
    if shape_state is None:  # init runs host code: initialise for real (needed anyway) and read the shapes there
        states = _fresh_states(algorithm, groups, keys)
        shape_state = jax.tree.map(lambda x: x[0], states[0])
    train_names = sorted(jax.eval_shape(algorithm.update, shape_state)[1])
    eval_names = sorted(jax.eval_shape(algorithm.evaluate, shape_state, keys[0]))
    return train_names, eval_names, states


def _check_request(config: config_lib.TrainConfig, schedule: _Schedule, eval_names: list[str], resume: bool,
                   note) -> None:
    """Rejects a ``run.stop_metric`` / ``run.select_metric`` the algorithm does not evaluate; notes a budget rounded
    up to whole updates."""
    rc = config.run
    if rc.stop_metric and rc.stop_metric not in eval_names:
        raise ValueError(f"run.stop_metric={rc.stop_metric!r} is not an evaluation metric of {config.algo} on "
                         f"{config.task.name}; allowed: {', '.join(eval_names)}")
    for name in config_lib.select_metrics(rc):
        if name not in eval_names:
            raise ValueError(f"run.select_metric={rc.select_metric!r}: {name!r} is not an evaluation metric of "
                             f"{config.algo} on {config.task.name}; allowed: {', '.join(eval_names)}")
    planned = schedule.num_updates * schedule.steps_per_update
    if planned != rc.total_timesteps and not resume:
        note(f"note: run.total_timesteps={rc.total_timesteps:,} is not a whole number of updates of "
             f"{schedule.steps_per_update:,} env steps; training {planned:,} env steps "
             f"({schedule.num_updates:,} update{'s' if schedule.num_updates != 1 else ''})")


def _initial_states(algorithm: Algorithm, config, groups, keys, checkpointer, resume: bool, log, note, run_dir,
                    states=None):
    """``(states per group, updates done, restored selection, wall seconds before)``: fresh states (``states`` when
    already initialised), or the newest intact checkpoint's (a damaged one is skipped with a ``note``); the selection
    is ``(selected params, selection meta)`` of a restored run with ``run.select_metric``, else None; the wall seconds
    are the training time the restored checkpoint had cost (0 for a fresh run, and for a checkpoint written before
    checkpoints recorded it)."""
    if states is None:
        states = _fresh_states(algorithm, groups, keys)
    if not resume:
        return states, 0, None, 0.0
    if checkpointer.latest_step() is None:
        # Killed before the first checkpoint: starting over reproduces the uninterrupted run exactly.
        log(f"{run_dir} has no checkpoint yet; starting it from the beginning")
        return states, 0, None, 0.0
    like = checkpoint_item(config, states, selected_params_like(algorithm, states))
    restored, meta = checkpointer.restore(like, checkpoint_config(config), fallback=True, warn=note,
                                        complete=completed_checkpoint_config)
    selection = None
    if isinstance(restored, dict):
        states, selection = restored["train"], (restored["selected"], meta["selection"])
    else:
        states = restored
    updates_done = int(meta["update"])
    log(f"resuming {run_dir} at update {updates_done} "
        f"({updates_done * int(algorithm.env_steps_per_update):,} env steps)")
    return states, updates_done, selection, float(meta.get("wall_s", 0.0))


def _open_logger(run_paths, config: config_lib.TrainConfig, columns: list[str], resume_update: int | None):
    """The run's metrics.csv / TensorBoard (/ W&B) logger, or None without a run folder."""
    if run_paths is None:
        return None
    rc = config.run
    wandb_run = None
    if rc.wandb:
        try:
            import wandb
        except ImportError:
            raise ValueError("run.wandb=true needs the optional 'wandb' package (pip install cashmarl[wandb])")
        wandb_run = wandb.init(project=rc.wandb_project, name=run_paths.root.name,
                               config={"algo": config.algo, **config_lib.to_dict(config)}, resume="allow")
    return MetricsLogger(run_paths.metrics_path, columns,
                         tensorboard_dir=run_paths.tensorboard_dir if rc.tensorboard else None,
                         wandb_run=wandb_run, resume_update=resume_update)


def _chunk_means(names: list[str], metrics_per_group: list[dict]) -> dict[str, np.ndarray]:
    """Per-seed training metrics: means over the chunk's updates (NaN-aware: e.g. a loss before replay warms up)."""
    train = {}
    for name in names:
        stacked = np.concatenate([np.asarray(m[name], dtype=np.float64) for m in metrics_per_group], axis=1)
        with np.errstate(all="ignore"):
            finite = np.isfinite(stacked)  # [length, S]
            counts = finite.sum(axis=0)
            sums = np.where(finite, stacked, 0.0).sum(axis=0)
            train[name] = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    return train


class _Training:
    """One call of :func:`run`: the seed groups' states and the host-side work between compiled chunks."""

    def __init__(self, algorithm: Algorithm, config, states, groups, keys, schedule: _Schedule, log,
                 train_names: list[str], eval_names: list[str], wall_before: float = 0.0):
        self.algorithm, self.config, self.groups, self.keys, self.schedule, self.log = (
            algorithm, config, groups, keys, schedule, log)
        self.shardings = [_seed_sharding(len(g), config.run.shard_seeds) for g in groups]
        self.states = [jax.device_put(s, sh) if sh is not None else s for s, sh in zip(states, self.shardings)]
        self.train_names, self.eval_names = train_names, eval_names
        self.evaluate_seeds = algorithm.programs.get("evaluate", lambda: jax.jit(jax.vmap(algorithm.evaluate)))
        self.rows: list[dict] = []
        self.compile_s = 0.0
        self.logger = None
        self.checkpointer = None
        metrics = config_lib.select_metrics(config.run)
        self.selection = Selection(metrics, algorithm, groups, self.states) if metrics else None
        self.start_time = time.perf_counter()
        self.wall_before = wall_before  # the training time of the checkpoint this call resumed from

    def elapsed(self) -> float:
        """This call's seconds since it started (what ``run.time_limit_s`` limits)."""
        return time.perf_counter() - self.start_time

    def run_wall_s(self) -> float:
        """The run's training seconds over every call that trained it: those up to the checkpoint this call resumed
        from (work done after that checkpoint by a killed call is not counted) plus this call's."""
        return self.wall_before + self.elapsed()

    def evaluate(self, update: int) -> dict[str, np.ndarray]:
        """Every seed's greedy evaluation after ``update`` updates (seeding.eval_key streams)."""
        per_seed: dict[str, list] = {n: [] for n in self.eval_names}
        for group, state in zip(self.groups, self.states):
            group_keys = jnp.stack([seeding.eval_key(self.keys[i], update) for i in group])
            result = jax.device_get(self.evaluate_seeds(state, group_keys))
            for name in self.eval_names:
                per_seed[name].extend(np.asarray(result[name]).reshape(-1).tolist())
        evaluation = {n: np.asarray(v) for n, v in per_seed.items()}
        if self.selection is not None:
            self.selection.consider(update, evaluation, self.states)
        return evaluation

    def reported_evaluation(self, last: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The run's final evaluation: the last one, or each seed's selected one (``run.select_metric``)."""
        return last if self.selection is None else self.selection.evaluation

    def write_row(self, update: int, train: dict | None, evaluation: dict | None) -> None:
        steps = update * self.schedule.steps_per_update
        row = {f"train/{k}": v for k, v in (train or {}).items()}
        row.update(evaluation or {})
        self.rows.append({"update": update, "env_steps": steps, **row})
        if self.logger is not None:
            self.logger.log(update, steps, row, self.run_wall_s())

    def save_checkpoint(self, update: int) -> None:
        if self.checkpointer is None:
            return
        meta = {"update": update, "env_steps": update * self.schedule.steps_per_update,
                "config": checkpoint_config(self.config), "wall_s": self.run_wall_s()}
        selected = None
        if self.selection is not None:
            meta["selection"] = self.selection.meta()
            selected = self.selection.params
        self.checkpointer.save(update, checkpoint_item(self.config, self.states, selected), meta)

    def run_chunk(self, length: int) -> tuple[dict, float]:
        """``length`` updates of every group; returns (per-seed chunk means, seconds excluding compilation)."""
        chunk_start, compile_before = time.perf_counter(), self.compile_s
        metrics_per_group = []
        for index, state in enumerate(self.states):
            sharding = self.shardings[index]
            key = ("chunk", length, len(self.groups[index]), None if sharding is None else len(jax.devices()))
            program = self.algorithm.programs.get(key, lambda: self._compile_chunk(length, state, index))
            self.states[index], metrics = program(state)
            metrics_per_group.append(metrics)
        metrics_per_group = jax.device_get(metrics_per_group)
        seconds = time.perf_counter() - chunk_start - (self.compile_s - compile_before)
        return _chunk_means(self.train_names, metrics_per_group), seconds

    def _compile_chunk(self, length: int, state, index: int):
        t0 = time.perf_counter()
        program = compile_chunk(self.algorithm, length, state)
        self.compile_s += time.perf_counter() - t0
        self.log(f"compiled a {length}-update chunk for {len(self.groups[index])} seed(s) in "
                 f"{time.perf_counter() - t0:.1f} s")
        return program


@dataclass(frozen=True)
class _LoopEnd:
    """Why the chunk loop ended (none of these: the whole budget was trained)."""

    stopped_early: bool = False  # stop_after_chunks (a simulated kill): no final evaluation
    reached_target: bool = False  # run.stop_metric reached run.stop_at
    hit_time_limit: bool = False  # run.time_limit_s passed (evaluated and checkpointed there)


def _final_eval(config, training: _Training, updates_done: int, evaluation: dict, end: _LoopEnd) -> dict:
    rc = config.run
    return {
        "algo": config.algo,
        "task": config.task.name,
        "architecture": config.network.architecture,
        "num_seeds": rc.num_seeds,
        "update": updates_done,
        "env_steps": updates_done * training.schedule.steps_per_update,
        "eval_episodes": rc.eval_episodes,
        "reached_stop_at": end.reached_target if rc.stop_metric else None,
        "hit_time_limit": end.hit_time_limit,
        "wall_s": training.run_wall_s(),  # summed over a resumed run's calls (docs/training.md)
        "revision": source_revision(),  # the code that finished the run (reproduce reports name it per cell)
        "metrics": _summary(training.reported_evaluation(evaluation)),
    } | ({} if training.selection is None else {
        "select_metric": rc.select_metric,
        "selected_update": training.selection.update.tolist(),
        "selected_env_steps": (training.selection.update * training.schedule.steps_per_update).tolist(),
    })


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
      resume: continue from ``run_dir``'s newest checkpoint (its config must equal ``config`` up to
        :data:`~cashmarl.training.config.NON_RESULT_FIELDS`; :func:`resume` takes it from the folder).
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
    source_revision()  # remembered now: final_eval.json names the code this run started with
    rc = config.run
    # `note`: warnings the user must see whatever the progress setting; `log`: progress notes.
    note = log if log is not None else (lambda message: print(message, file=sys.stderr))
    if log is None:
        log = note if rc.progress else (lambda message: None)
    schedule = _Schedule.of(config, algorithm)
    groups = seed_groups(rc)
    keys = seed_keys(rc.seed, rc.num_seeds)
    # --- everything that can be wrong with the request, before any file is written or anything is compiled
    run_paths = _check_run_folder(run_dir, resume, overwrite)
    train_names, eval_names, states = _metric_names(algorithm, groups, keys)
    _check_request(config, schedule, eval_names, resume, note)
    if on_start is not None:
        on_start(schedule.num_updates * schedule.steps_per_update)
    # --- run folder, initial states, checkpoint restore
    run_paths, checkpointer = _open_run_folder(run_dir, run_paths, config, overwrite)
    states, updates_done, selection, wall_before = _initial_states(algorithm, config, groups, keys, checkpointer,
                                                                   resume, log, note, run_dir, states)
    training = _Training(algorithm, config, states, groups, keys, schedule, log, train_names, eval_names,
                         wall_before)
    if selection is not None:
        training.selection.restore(*selection)
    training.checkpointer = checkpointer
    training.logger = _open_logger(run_paths, config, [f"train/{n}" for n in training.train_names]
                                   + training.eval_names, updates_done if updates_done else None)
    last_eval = None
    if updates_done == 0:
        last_eval = training.evaluate(0)
        training.write_row(0, None, last_eval)
    end, updates_done, last_eval = _train_chunks(training, updates_done, last_eval, stop_after_chunks)
    final_eval = None
    if not end.stopped_early:
        if last_eval is None:
            last_eval = training.evaluate(updates_done)  # resumed a finished run: same keys, same numbers
        final_eval = _final_eval(config, training, updates_done, last_eval, end)
        if run_paths is not None:
            atomic_write_text(run_paths.final_eval_path, json.dumps(final_eval, indent=2) + "\n")
    if checkpointer is not None:
        checkpointer.close()
    return RunResult(states=training.states, final_eval=final_eval, updates_done=updates_done, rows=training.rows,
                     compile_s=training.compile_s, run_dir=run_paths.root if run_paths is not None else None,
                     stopped_early=end.stopped_early)


def _train_chunks(training: _Training, updates_done: int, last_eval, stop_after_chunks):
    """The chunk loop: train, evaluate, log, checkpoint, stop early (``stop_after_chunks``, ``run.stop_metric``,
    ``run.time_limit_s``: at the first chunk end after it, with an evaluation and a checkpoint there). Returns
    (:class:`_LoopEnd`, updates_done, last evaluation)."""
    rc, schedule = training.config.run, training.schedule
    progress = _Progress(rc.progress, schedule.num_updates * schedule.steps_per_update,
                         updates_done * schedule.steps_per_update, rc.num_seeds)
    chunks_run, end = 0, _LoopEnd()
    try:
        while updates_done < schedule.num_updates:
            if stop_after_chunks is not None and chunks_run >= stop_after_chunks:
                end = _LoopEnd(stopped_early=True)
                break
            length = min(schedule.chunk_updates, schedule.num_updates - updates_done)
            train, seconds = training.run_chunk(length)
            updates_done += length
            chunks_run += 1
            is_last = updates_done >= schedule.num_updates
            out_of_time = bool(rc.time_limit_s) and training.elapsed() >= rc.time_limit_s
            evaluation = None
            if is_last or out_of_time or schedule.crossed(schedule.eval_every, updates_done, length):
                evaluation = last_eval = training.evaluate(updates_done)
            training.write_row(updates_done, train, evaluation)
            checkpointed = is_last or out_of_time or schedule.crossed(schedule.checkpoint_every, updates_done, length)
            if checkpointed:
                training.save_checkpoint(updates_done)
            steps_per_s = length * schedule.steps_per_update * rc.num_seeds / max(seconds, 1e-9)
            progress.update(length * schedule.steps_per_update, steps_per_s, evaluation)
            stop_value = float(np.mean(evaluation[rc.stop_metric])) if evaluation is not None and rc.stop_metric \
                else None
            if stop_value is not None and stop_value >= rc.stop_at:
                if not checkpointed:
                    training.save_checkpoint(updates_done)  # the stopped run's policy, for cashmarl eval / render
                if not is_last:
                    training.log(f"stopping at {updates_done * schedule.steps_per_update:,} env steps: mean "
                                 f"{rc.stop_metric} {stop_value:.3f} >= run.stop_at={rc.stop_at}")
                end = _LoopEnd(reached_target=True)
                break
            if out_of_time and not is_last:
                training.log(f"stopping at {updates_done * schedule.steps_per_update:,} env steps: "
                             f"run.time_limit_s={rc.time_limit_s:g} reached")
                end = _LoopEnd(hit_time_limit=True)
                break
    finally:
        progress.close()
        if training.logger is not None:
            training.logger.close()
    return end, updates_done, last_eval


def train_from_config(
    config: config_lib.TrainConfig, run_dir: str | Path | None = None, **kwargs
) -> RunResult:
    """Builds the algorithm of ``config`` and runs it (what ``cashmarl train`` does)."""
    return run(build_algorithm(config), config, run_dir=run_dir, **kwargs)


def resume(run_dir: str | Path, progress: bool | None = None, overrides: Mapping | None = None,
           **kwargs) -> RunResult:
    """Continues the run in ``run_dir`` from its newest checkpoint (``cashmarl train --resume``).

    Everything comes from the folder's config.yaml, except ``progress`` (overrides ``run.progress``) and
    ``overrides`` (nested, :func:`~cashmarl.training.config.apply_overrides` form), which may change only
    :data:`~cashmarl.training.config.NON_RESULT_FIELDS` — the checkpoint cadence and what the run logs, e.g.
    ``{"run": {"checkpoint_interval": 100_000}}``; config.yaml is rewritten with them, so the folder keeps describing
    the run. A finished run (see :func:`finished_eval`) is left as it is, config.yaml included: the result has
    ``already_finished=True``.

    Raises:
      ValueError: ``run_dir`` is not a run folder, or ``overrides`` changes a field that changes the result.
    """
    run_paths, config = rundir_lib.open_existing(run_dir)
    changed = config_lib.apply_overrides(config, overrides) if overrides else config
    differences = config_lib.result_differences(config_lib.to_dict(config), config_lib.to_dict(changed))
    if differences:
        key, had, wants = differences[0]
        raise ValueError(f"a resumed run cannot change {key} ({had!r} in {run_paths.config_path}, {wants!r} "
                         f"asked); it may change only {', '.join(config_lib.NON_RESULT_FIELDS)}")
    finished = finished_eval(run_paths, config)
    if finished is not None:  # nothing to resume, so nothing rewritten
        return RunResult(states=[], final_eval=finished, updates_done=int(finished.get("update", 0)),
                         run_dir=run_paths.root, already_finished=True)
    if changed != config:
        rundir_lib.write_config(run_paths, changed)
        config = changed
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
