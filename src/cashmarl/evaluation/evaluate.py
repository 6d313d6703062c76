"""Evaluate a trained run: load its checkpoint, roll it out greedily on any team set, report task metrics and SND.

``cashmarl eval RUN --teams train|test|FILE`` is :func:`evaluate_run` on :func:`load_run`. Everything that trains or
rolls out is reused, never copied: the run folder and config (:mod:`cashmarl.training.rundir`,
:mod:`cashmarl.training.config`), the algorithm (built through the engine's registry, so every algorithm and
architecture loads the same way), the orbax checkpoint (:class:`cashmarl.training.checkpoint.Checkpointer`), the
one greedy rollout and its task metrics (:mod:`cashmarl.training.rollout`), and SND (:mod:`cashmarl.evaluation.snd`)
computed on the *same* rollouts.

Teams of another size than trained
    The shared architectures' parameters do not depend on the number of robots N; what they depend on is the width
    of a robot's inputs: the task observation ``D`` (it holds the offsets of the K observed teammates) and the
    teammate-capability block ``K x m``. With the full observation (``K = N - 1``, the paper's 3/4-robot tasks) a
    team of another size changes both, so **no** architecture transfers. A run trained with the k-nearest-neighbour
    observation (``task.neighbours = k``, the paper's 12-robot variant) keeps ``K = k`` for any team of more than
    ``k`` robots, so CASH, RNN-EXP and RNN-IMP evaluate on any team size ``N > k``. RNN-ID (one-hot robot-slot IDs
    need the full observation and the trained N) and INDV (one network per trained robot slot) always need the
    trained N. :func:`check_team_size` states these rules and raises a one-line error otherwise.

Online capability changes
    ``capability_change="failure"`` / ``"battery_drain"`` (``cashmarl eval --capability-change failure|battery-drain``)
    evaluates zero-shot under the paper's Failure / Battery Drain (:func:`cashmarl.tasks.capability_changes.
    paper_change` with the task's declared capabilities and rate): the env is wrapped in ``WithCapabilityChange``,
    which changes the capabilities after the step and before the next observation, so a capability-aware policy
    acts on the changed values from the next step on. A :class:`~cashmarl.tasks.capability_changes.CapabilityChange`
    gives any other change.

Team coverage
    An explicit team table is cycled (episode ``e`` plays team ``e mod T``; 32 episodes on the paper's 10 test teams
    play every team 3-4 times), so repeated evaluations see the same teams; a pool is sampled (one draw per episode,
    the same draws for every seed). A run trained with one fixed team per seed (INDV, RNN-ID) is evaluated on "train"
    with each seed's own team, as the engine does.

References:
  docs/evaluation.md (SND; the paper's greedy test rollouts, 32 episodes x 50 steps; one trained model evaluated on
  training and test teams, where the reference code needed separate runs).
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from cashmarl.evaluation import snd as snd_lib
from cashmarl.tasks.base import PolicyInputs
from cashmarl.training import config as config_lib
from cashmarl.training import engine
from cashmarl.training import rollout
from cashmarl.training import rundir as rundir_lib
from cashmarl.training import seeding
from cashmarl.training.checkpoint import CheckpointError, Checkpointer

__all__ = [
    "TEAM_CHOICES",
    "MEMBER_ORDER_CHOICES",
    "CAPABILITY_CHANGE_CHOICES",
    "TrainedRun",
    "EvalResult",
    "LoadedPolicy",
    "load_run",
    "load_policy",
    "resolve_eval_teams",
    "check_team_size",
    "evaluate_run",
    "evaluate_trained",
    "format_result",
]

TEAM_CHOICES = ("train", "test", "validation")
"""Named team choices of ``cashmarl eval --teams``: the run's training teams (``task.train_teams``) or its test
teams (``task.test_teams``); anything else is read as a team file (docs/teams.md)."""

MEMBER_ORDER_CHOICES = ("listed", "all")
"""``cashmarl eval --member-orders`` values: the teams as their table lists them, or every member order of every
team (:meth:`~cashmarl.tasks.teams.TeamSet.every_order`), which measures what a policy owes to the numbering."""

CAPABILITY_CHANGE_CHOICES = ("failure", "battery-drain")
"""``cashmarl eval --capability-change`` values: the paper's Failure and Battery Drain (``"battery_drain"`` is
accepted in Python too)."""

# ---------------------------------------------------------------------------------------------------------------
# Loading a run


@dataclasses.dataclass(frozen=True)
class TrainedRun:
    """A run folder's newest (or chosen) checkpoint, ready to evaluate.

    Attributes:
      root: the run folder.
      config: its resolved :class:`~cashmarl.training.config.TrainConfig`.
      algorithm: the algorithm built from ``config`` (engine registry).
      network: the agent (actor / Q) network, built for the trained team size.
      params: agent-network parameters of every seed, stacked on a leading seed axis ``[S, ...]``: with
        ``run.select_metric``, each seed's selected policy (``selected_update``), else the checkpoint's.
      seed_teams: ``[S, N, m]`` each seed's fixed training team (``task.team_sampling="fixed-per-seed"``), else None.
      update: the checkpoint's update counter; env_steps: env transitions trained.
      selected_update: ``[S]`` the update each seed's params come from (``run.select_metric``), else None.
    """

    root: Path
    config: config_lib.TrainConfig
    algorithm: Any
    network: Any
    params: Any
    seed_teams: Any
    update: int
    env_steps: int
    selected_update: Any = None

    @property
    def num_seeds(self) -> int:
        return int(jax.tree.leaves(self.params)[0].shape[0])

    def seed_params(self, seed: int = 0):
        """The agent-network parameters of training seed ``seed``."""
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < self.num_seeds:
            raise ValueError(f"seed={seed!r} is not a seed of {self.root}; allowed: 0..{self.num_seeds - 1}")
        return jax.tree.map(lambda leaf: leaf[seed], self.params)


def _abstract_group_state(algorithm, keys, group):
    """Shapes/dtypes of a seed group's stacked state, without initialising it (DAgger's init collects expert data;
    QMIX's allocates the replay buffer). Falls back to a real per-seed init if ``init`` cannot be traced."""

    def stacked(group_keys):
        states = [algorithm.init(group_keys[position], seed) for position, seed in enumerate(group)]
        return jax.tree.map(lambda *leaves: jnp.stack(leaves), *states)

    group_keys = jnp.stack([keys[seed] for seed in group])
    try:
        return jax.eval_shape(stacked, group_keys)
    except Exception:  # noqa: BLE001 - host-side code in init (e.g. int() of an array); a real error re-raises below
        return stacked(group_keys)  # per seed on the host, outside any vmap (docs/architecture.md)


def load_run(run_dir: str | os.PathLike, update: int | None = None) -> TrainedRun:
    """Loads the newest (or the ``update``-th) checkpoint of a run folder written by ``cashmarl train``.

    Raises:
      ValueError: one line — the folder does not exist, is no run folder, has no complete checkpoint, or its
        checkpoint does not match its config.
    """
    root = Path(run_dir)
    if root.exists() and not root.is_dir():
        raise ValueError(f"run folder {str(root)!r} is a file, not a run folder")
    if not root.is_dir():
        raise ValueError(f"run folder {str(root)!r} does not exist")
    run_paths, config = rundir_lib.open_existing(root)
    checkpoint_dir = run_paths.checkpoint_dir
    if not checkpoint_dir.is_dir() or not any(p.name.isdigit() for p in checkpoint_dir.iterdir()):
        raise ValueError(f"run folder {str(root)!r} has no checkpoint yet (training has not reached one)")
    algorithm = engine.build_algorithm(config)
    keys = engine.seed_keys(config.run.seed, config.run.num_seeds)
    like = [_abstract_group_state(algorithm, keys, group) for group in engine.seed_groups(config.run)]
    checkpointer = Checkpointer(checkpoint_dir, keep=config.run.keep_checkpoints)
    item = engine.checkpoint_item(config, like, engine.selected_params_like(algorithm, like))
    try:
        restored, meta = checkpointer.restore(item, engine.checkpoint_config(config), update=update,
                                             complete=engine.completed_checkpoint_config)
    except CheckpointError as error:
        raise ValueError(str(error)) from None
    finally:
        checkpointer.close()
    if isinstance(restored, dict):  # run.select_metric: each seed's selected policy is the run's policy
        states, params = restored["train"], restored["selected"]
    else:
        params_of, _ = algorithm.policy()
        states, params = restored, [jax.vmap(params_of)(state) for state in restored]
    params = jax.tree.map(lambda *leaves: jnp.concatenate(leaves), *params)
    seed_teams = None
    if config.task.team_sampling == "fixed-per-seed":
        seed_teams = jnp.concatenate([jnp.asarray(algorithm.team(state), jnp.float32) for state in states])
    update_done = int(meta["update"])
    return TrainedRun(
        root=root,
        config=config,
        algorithm=algorithm,
        network=algorithm.agent_network,
        params=params,
        seed_teams=seed_teams,
        update=update_done,
        env_steps=int(meta.get("env_steps", update_done * algorithm.env_steps_per_update)),
        selected_update=np.asarray(meta["selection"]["update"]) if "selection" in meta else None,
    )


# ---------------------------------------------------------------------------------------------------------------
# Teams and team sizes


def resolve_eval_teams(config: config_lib.TrainConfig, teams="test"):
    """The :class:`~cashmarl.tasks.teams.TeamSet` of an evaluation: ``"train"`` / ``"test"`` / ``"validation"`` (the
    run's own ``task.train_teams`` / ``task.test_teams`` / ``task.validation_teams``, the shipped validation split
    when that is unset), a team-file path, a mapping or a ``TeamSet``.

    Raises:
      ValueError: one line naming the bad file or value (from the team loader).
    """
    from cashmarl.tasks.teams import TeamSet, resolve_teams

    task = config.task
    if isinstance(teams, TeamSet):
        if teams.task != task.name:
            raise ValueError(f"team set is for task {teams.task!r}, but the run was trained on {task.name!r}")
        return teams
    if isinstance(teams, str) and teams in TEAM_CHOICES:
        spec = {"train": task.train_teams, "test": task.test_teams,
                "validation": task.validation_teams or "validation"}[teams]
        return resolve_teams(spec, task.name, task.num_agents)
    if isinstance(teams, (str, os.PathLike)):
        path = Path(teams)
        if not path.is_file():
            raise ValueError(
                f"--teams {str(teams)!r} is neither {' nor '.join(map(repr, TEAM_CHOICES))} nor an existing team file"
            )
        return resolve_teams(str(path), task.name)
    return resolve_teams(teams, task.name)


def check_team_size(config: config_lib.TrainConfig, trained_size: int, team_size: int) -> None:
    """Raises a one-line ValueError unless a policy trained with ``config`` on ``trained_size`` robots can act in
    teams of ``team_size`` (see the module docstring for the rules)."""
    if team_size == trained_size:
        return
    arch = config.network.architecture
    where = f"trained on {trained_size} robots, asked for a team of {team_size}"
    if not config_lib.architecture_of(arch).size_free:
        why = "one network per robot slot" if arch == "indv" else "one-hot robot-slot IDs of the trained team size"
        raise ValueError(f"{arch} ({why}) cannot change team size ({where}); evaluate on teams of {trained_size}")
    k = config.task.neighbours
    if k is None:
        raise ValueError(
            f"this run observes all N-1 teammates, so its input width depends on N ({where}); train with "
            "task.neighbours=k (k-nearest observation) to evaluate on other team sizes"
        )
    if team_size <= k:
        raise ValueError(f"this run observes the {k} nearest teammates, so a team needs more than {k} robots ({where})")


# ---------------------------------------------------------------------------------------------------------------
# Online capability changes


def _change_key(capability_change):
    """What identifies ``capability_change`` (None, a kind of :data:`~cashmarl.tasks.capability_changes.KINDS` or a
    ``CapabilityChange``) in a cache key; raises a one-line ValueError naming the allowed values."""
    from cashmarl.tasks.capability_changes import KINDS, CapabilityChange

    if capability_change is None or isinstance(capability_change, CapabilityChange):
        return capability_change
    kind = capability_change.replace("-", "_") if isinstance(capability_change, str) else None
    if kind not in KINDS:
        raise ValueError(f"capability change {capability_change!r} is not allowed; choose "
                         f"{' or '.join(CAPABILITY_CHANGE_CHOICES)} (or give a CapabilityChange)")
    return kind


def _eval_env(config: config_lib.TrainConfig, teamset, capability_change=None):
    """The env of an evaluation: the run's task (and k-NN option) on ``teamset``, wrapped in the capability change.

    Returns ``(env, change)``, ``change`` the resolved ``CapabilityChange`` or None.
    """
    from cashmarl.tasks.registry import make

    options = {} if config.task.neighbours is None else {"neighbours": config.task.neighbours}
    return with_capability_change(make(config.task.name, teams=teamset, **options), capability_change)


def with_capability_change(env, capability_change=None):
    """``(env wrapped in the change, the resolved CapabilityChange)``, or ``(env, None)`` without one.

    ``capability_change``: None, a kind (``"failure"``, ``"battery-drain"`` / ``"battery_drain"``: the task's paper
    change) or a ``CapabilityChange``; anything else raises a one-line ValueError naming the allowed values.
    """
    from cashmarl.tasks.capability_changes import WithCapabilityChange, paper_change

    change = _change_key(capability_change)
    if change is None:
        return env, None
    if isinstance(change, str):
        change = paper_change(env, change)
    return WithCapabilityChange(env, change), change


def _describe_change(env, change) -> dict | None:
    """The JSON-ready description of a capability change (``info["capability_change"]``)."""
    if change is None:
        return None
    return {"kind": change.kind, "capabilities": list(change.capabilities), "factor": float(change.factor),
            "at_step": int(env.at_step) if change.kind == "failure" else None}


# ---------------------------------------------------------------------------------------------------------------
# Evaluation


@dataclasses.dataclass(frozen=True)
class EvalResult:
    """One evaluation of a run (every seed) on one team set.

    Attributes:
      info: what was evaluated (run, algorithm, task, architecture, update, teams, episodes, seed, capability
        change: None or its kind, capabilities, factor and, for a failure, the step it follows).
      per_seed: metric name -> ``[S]`` per-seed means over the episodes (``team_return``, ``success``,
        ``fires_extinguished`` or ``makespan``, ``snd``).
      snd_matrix: ``[S, N, N]`` per-seed SND distance matrices.
      per_team: for an explicit team table, one dict per team (its robots, episodes played, seed-mean metrics).
    """

    info: dict
    per_seed: dict
    snd_matrix: np.ndarray
    per_team: list

    def summary(self, n_resamples: int = 10_000) -> dict:
        """JSON-ready: ``info`` + ``metrics`` (mean, std ddof=1, 95% bootstrap CI, per seed) + SND matrix + teams."""
        from cashmarl.evaluation.stats import summarise_seeds

        metrics = {}
        for name, values in self.per_seed.items():
            values = np.asarray(values, np.float64)
            finite = values[np.isfinite(values)]
            entry = {"per_seed": [_json_float(v) for v in values]}
            if finite.size:
                summary = summarise_seeds(finite, n_resamples=n_resamples)
                entry.update(mean=summary.mean, std=_json_float(summary.std), ci_low=summary.ci_low,
                             ci_high=summary.ci_high, n=summary.n)
            metrics[name] = entry
        return {
            **self.info,
            "metrics": metrics,
            "snd_matrix_mean": np.asarray(self.snd_matrix).mean(axis=0).round(6).tolist(),
            "per_team": self.per_team,
        }


def _json_float(value) -> float | None:
    value = float(value)
    return None if math.isnan(value) or math.isinf(value) else value


# Compiled evaluators by (resolved config, team size, episodes, capability change): the program depends only on
# these (parameters, keys and teams are its inputs), so evaluating several team sets or checkpoints of a run
# compiles once.
_EVALUATORS: dict = {}
_MAX_CACHED = 8


class _Evaluator:
    """The compiled ``(params [S], keys [S], teams [S, E, N, m]) -> per-episode metrics, SND`` of one env + network.

    One program serves every team set of one team size (teams are explicit inputs), so ID and OOD evaluation of a
    run compile once. ``change``: the ``CapabilityChange`` ``env`` is wrapped in, or None.
    """

    def __init__(self, env, network, episodes: int, change=None):
        self.env, self.network, self.episodes, self.change = env, network, episodes, change
        policy = rollout.greedy_policy(network)

        def one_seed(params, key, teams):
            played = rollout.rollout_episodes(env, policy, params, key, episodes, teams=teams, keep_inputs=True)
            metrics = rollout.episode_metrics(played)
            value, matrix = snd_lib.network_snd(network, params, played.inputs)
            return metrics, value, matrix

        self._program = jax.jit(jax.vmap(one_seed))

    def __call__(self, params, keys, teams):
        return jax.device_get(self._program(params, keys, teams))


def _episode_teams(teamset, episodes: int, key) -> tuple[np.ndarray, np.ndarray | None]:
    """``([E, N, m] teams, [E] table index or None)``: a table cycled over episodes, a pool sampled."""
    if teamset.teams is not None:
        index = np.arange(episodes) % teamset.teams.shape[0]
        return np.asarray(teamset.teams, np.float32)[index], index
    draws = jax.vmap(teamset.sample)(jax.random.split(key, episodes))
    return np.asarray(draws, np.float32), None


def evaluate_trained(
    trained: TrainedRun,
    teams="test",
    *,
    episodes: int = 32,
    seed: int = 0,
    capability_change=None,
    member_orders: str = "listed",
    cache: dict | None = None,
) -> EvalResult:
    """Evaluates every seed of a loaded run greedily on ``teams`` (see :func:`resolve_eval_teams`).

    Args:
      trained: from :func:`load_run`.
      teams: ``"train"``, ``"test"``, a team file, a mapping or a TeamSet.
      episodes: greedy episodes per seed (paper: 32).
      seed: evaluation seed (seed ``i`` of the run uses ``fold_in(PRNGKey(seed), i)``).
      capability_change: None, ``"failure"`` or ``"battery_drain"`` (``"battery-drain"``): the paper's online
        change for the run's task, applied in every episode; or any ``CapabilityChange``.
      member_orders: ``"listed"`` (the teams as given) or ``"all"``: every member order of every team, episodes
        cycled order-major over them (``TeamSet.every_order``; ``T · N!`` episodes play each once).
      cache: where compiled evaluators are kept between calls (default: a small module-level cache).
    """
    from cashmarl.networks.agents import InputSpec, make_agent_network

    change_key = _change_key(capability_change)
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} must be a positive integer")
    config = trained.config
    teamset = resolve_eval_teams(config, teams)
    trained_size = trained.network.spec.num_agents
    check_team_size(config, trained_size, teamset.team_size)
    label = teams if isinstance(teams, str) and teams in TEAM_CHOICES else "file"
    own_teams = _evaluates_own_teams(config, teams, teamset, trained_size)
    teamset = _with_member_orders(teamset, member_orders, own_teams)

    cache = _EVALUATORS if cache is None else cache
    cache_key = (config_lib.dump_yaml(config), teamset.team_size, int(episodes), change_key)
    evaluator = cache.get(cache_key)
    if evaluator is None:
        env, change = _eval_env(config, teamset, change_key)
        spec = InputSpec.from_env(env)
        trained_spec = trained.network.spec
        if (spec.obs_dim, spec.num_teammates, spec.num_capabilities) != (
            trained_spec.obs_dim, trained_spec.num_teammates, trained_spec.num_capabilities
        ):
            raise ValueError(
                f"a team of {teamset.team_size} robots gives inputs (obs {spec.obs_dim}, {spec.num_teammates} "
                f"teammates) that differ from the trained ones (obs {trained_spec.obs_dim}, "
                f"{trained_spec.num_teammates} teammates)"
            )
        network = trained.network if spec == trained_spec else make_agent_network(trained.network.config, spec)
        evaluator = _Evaluator(env, network, episodes, change=change)
        if len(cache) >= _MAX_CACHED:
            cache.pop(next(iter(cache)))
        cache[cache_key] = evaluator

    num_seeds = trained.num_seeds
    keys = jnp.stack(seeding.seed_keys(seed, num_seeds))
    if own_teams:
        episode_teams = np.broadcast_to(
            np.asarray(trained.seed_teams)[:, None], (num_seeds, episodes) + trained.seed_teams.shape[1:]
        )
        table_index = None
    else:
        one, table_index = _episode_teams(teamset, episodes, seeding.eval_teams_key(seed))
        episode_teams = np.broadcast_to(one, (num_seeds,) + one.shape)
    metrics, snd_values, snd_matrix = evaluator(trained.params, keys, jnp.asarray(episode_teams))

    per_episode = {name: np.asarray(values, np.float64) for name, values in metrics.items()}  # [S, E]
    per_seed = {name: values.mean(axis=1) for name, values in per_episode.items()}
    per_seed["snd"] = np.asarray(snd_values, np.float64)
    per_team = []
    if table_index is not None:
        for team_number, robots in enumerate(np.asarray(teamset.teams)):
            played = table_index == team_number
            if not played.any():
                continue
            per_team.append({
                "team": team_number,
                "robots": np.round(robots, 6).tolist(),
                "episodes_per_seed": int(played.sum()),
                **{name: float(values[:, played].mean()) for name, values in per_episode.items()},
            })
    info = {
        "run": str(trained.root),
        "algo": config.algo,
        "task": config.task.name,
        "architecture": config.network.architecture,
        "update": trained.update,
        "env_steps": trained.env_steps,
        "num_seeds": num_seeds,
        "teams": "train (each seed's own team)" if own_teams else label if label != "file" else str(teams),
        "team_source": teamset.source,
        "team_size": int(teamset.team_size),
        "trained_team_size": int(trained_size),
        "num_teams": None if teamset.teams is None else int(teamset.teams.shape[0]),
        "episodes": int(episodes),
        "seed": int(seed),
        "capability_change": _describe_change(evaluator.env, evaluator.change),
        "member_orders": member_orders,
    }
    return EvalResult(info=info, per_seed=per_seed, snd_matrix=np.asarray(snd_matrix), per_team=per_team)


def _evaluates_own_teams(config: config_lib.TrainConfig, teams, teamset, trained_size: int) -> bool:
    """Whether ``teams`` means each seed's own fixed training team (``"train"`` of a ``fixed-per-seed`` run, at the
    trained size: INDV / RNN-ID), which :func:`load_run` restores as ``TrainedRun.seed_teams``."""
    return (isinstance(teams, str) and teams == "train" and config.task.team_sampling == "fixed-per-seed"
            and teamset.team_size == trained_size)


def _with_member_orders(teamset, member_orders, own_teams: bool):
    """``teamset`` for ``member_orders`` (:data:`MEMBER_ORDER_CHOICES`); one-line ValueError for a bad value, or
    for ``"all"`` on the fixed team of each seed (INDV / RNN-ID), which is not a table."""
    if member_orders not in MEMBER_ORDER_CHOICES:
        raise ValueError(f"member_orders={member_orders!r} is not allowed; choose {' or '.join(MEMBER_ORDER_CHOICES)}")
    if member_orders == "listed":
        return teamset
    if own_teams:
        raise ValueError("member_orders='all' needs a team table or pool; this run's 'train' teams are one fixed "
                         "team per seed (evaluate them in every order with a team file)")
    return teamset.every_order()


def _open_config(run_dir) -> config_lib.TrainConfig:
    root = Path(run_dir)
    if root.exists() and not root.is_dir():
        raise ValueError(f"run folder {str(root)!r} is a file, not a run folder")
    if not root.is_dir():
        raise ValueError(f"run folder {str(root)!r} does not exist")
    return rundir_lib.open_existing(root)[1]


def _trained_team_size(config: config_lib.TrainConfig) -> int:
    from cashmarl.tasks.teams import resolve_teams

    return resolve_teams(config.task.train_teams, config.task.name, config.task.num_agents).team_size


def evaluate_run(run_dir, teams="test", *, episodes: int = 32, seed: int = 0, update: int | None = None,
                 capability_change=None, member_orders: str = "listed") -> EvalResult:
    """``cashmarl eval``: :func:`load_run` then :func:`evaluate_trained`. The team choice, the member orders and the
    capability change are checked against the run's config before the checkpoint is loaded, so bad input fails
    fast."""
    config = _open_config(run_dir)
    teamset = resolve_eval_teams(config, teams)
    trained_size = _trained_team_size(config)
    check_team_size(config, trained_size, teamset.team_size)
    teamset = _with_member_orders(teamset, member_orders, _evaluates_own_teams(config, teams, teamset, trained_size))
    if capability_change is not None:
        _eval_env(config, teamset, capability_change)  # the task must declare what the change degrades
    return evaluate_trained(load_run(run_dir, update=update), teams, episodes=episodes, seed=seed,
                            capability_change=capability_change, member_orders=member_orders)


_METRIC_ORDER = ("team_return", "success", "fires_extinguished", "makespan", "snd")


def _change_lines(change: dict | None) -> list[str]:
    if change is None:
        return []
    names = ", ".join(change["capabilities"])
    if change["kind"] == "failure":
        return [f"capability change: failure — one robot drawn per episode has {names} x{change['factor']:g} "
                f"after step {change['at_step']}"]
    return [f"capability change: battery drain — every robot's {names} x{change['factor']:g} after every step"]


def format_result(result: EvalResult, summary: dict | None = None) -> str:
    """A plain-text table of an evaluation (what ``cashmarl eval`` prints)."""
    summary = summary or result.summary()
    info = result.info
    size = info["team_size"]
    teams = f"{info['num_teams']} teams" if info["num_teams"] else "a robot pool"
    if info["teams"].startswith("train (each"):
        teams = "one fixed team per seed"
    if info.get("member_orders") == "all" and info["num_teams"]:
        teams = f"{info['num_teams']} teams: every member order of {info['num_teams'] // math.factorial(size)} teams"
    # A named choice is the run's own setting, which may point elsewhere than its name (a run trained with
    # task.test_teams=validation): say which file it is.
    where = f"{info['teams']}, {info['team_source']}" if info["teams"] in TEAM_CHOICES else info["teams"]
    lines = [
        f"{info['algo']} / {info['task']} / {info['architecture']}: update {info['update']} "
        f"({info['env_steps']:,} env steps), {info['num_seeds']} seed(s)",
        f"teams: {where} ({teams} of {size} robots, trained on {info['trained_team_size']}); "
        f"{info['episodes']} greedy episodes per seed",
        *_change_lines(info.get("capability_change")),
        "",
        f"{'metric':<20} {'mean ± std':>20} {'95% CI':>22}   per seed",
    ]
    names = [n for n in _METRIC_ORDER if n in summary["metrics"]] + sorted(
        n for n in summary["metrics"] if n not in _METRIC_ORDER
    )
    for name in names:
        entry = summary["metrics"][name]
        if "mean" not in entry:
            lines.append(f"{name:<20} {'n/a':>20}")
            continue
        std = "n/a" if entry["std"] is None else f"{entry['std']:.3f}"
        interval = f"[{entry['ci_low']:.3f}, {entry['ci_high']:.3f}]"
        seeds = " ".join("nan" if v is None else f"{v:.3f}" for v in entry["per_seed"])
        lines.append(f"{name:<20} {entry['mean']:>10.3f} ± {std:<7} {interval:>22}   {seeds}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------------------
# A loaded policy for users


class LoadedPolicy:
    """One trained seed's greedy policy, usable inside ``jax.lax.scan`` / ``jax.vmap`` / ``jax.jit``.

    ``act(key, state_or_inputs, carry, reset=False) -> (actions, carry)``: ``state_or_inputs`` is an env state (its
    :class:`PolicyInputs` are taken with ``env.policy_inputs``) or a ``PolicyInputs`` ``[..., N, ...]``; ``carry``
    is ``[..., N, H]`` (start from :meth:`initial_carry`); ``reset`` (bool, ``[...]``) zeroes the carry first, pass
    the previous step's ``done`` when episodes auto-reset. ``actions`` is ``{agent: int32 [...]}`` ready for
    ``env.step``. ``key`` is accepted for the signature of stochastic policies; greedy acting ignores it.

    Example::

        policy = cashmarl.load_policy("runs/qmix-firefighting-cash-s0")
        env = policy.env

        def step(loop, key):
            state, carry = loop
            key_act, key_env = jax.random.split(key)
            actions, carry = policy.act(key_act, state, carry)
            _, state, rewards, dones, info = env.step(key_env, state, actions)
            return (state, carry), info["success"]

        _, state = env.reset(jax.random.PRNGKey(0))
        _, success = jax.lax.scan(step, (state, policy.initial_carry()), jax.random.split(jax.random.PRNGKey(1), 50))
    """

    def __init__(self, env, network, params, config: config_lib.TrainConfig, seed: int):
        self.env, self.network, self.params, self.config, self.seed = env, network, params, config, seed

    def initial_carry(self, batch_shape=()) -> jax.Array:
        """Zeros ``[*batch_shape, N, H]``."""
        return self.network.initial_carry(batch_shape)

    def inputs(self, state_or_inputs) -> PolicyInputs:
        if isinstance(state_or_inputs, PolicyInputs):
            return state_or_inputs
        return self.env.policy_inputs(state_or_inputs)

    def q_values(self, state_or_inputs, carry, reset=False):
        """``(carry, out [..., N, A])``: Q-values (QMIX) or action logits (MAPPO, DAgger)."""
        inputs = self.inputs(state_or_inputs)
        lead = jnp.shape(inputs.observation)[:-2]
        resets = jnp.broadcast_to(jnp.asarray(reset, bool), lead)
        return self.network.step(self.params, carry, inputs, resets)

    def act(self, key, state_or_inputs, carry, reset=False):
        del key  # greedy
        carry, out = self.q_values(state_or_inputs, carry, reset)
        actions = jnp.argmax(out, axis=-1).astype(jnp.int32)
        return {agent: actions[..., i] for i, agent in enumerate(self.env.agents)}, carry

    def __repr__(self):
        c = self.config
        return f"LoadedPolicy({c.algo}/{c.task.name}/{c.network.architecture}, seed {self.seed}, {self.env.num_agents} robots)"


def load_policy(run_dir, *, seed: int = 0, teams="test", update: int | None = None,
                capability_change=None) -> LoadedPolicy:
    """One-liner for users: the greedy policy of training seed ``seed`` of a run folder, with an env to act in.

    ``teams`` picks the env's team set (``"train"``, ``"test"``, a team file — possibly of another size, see
    :func:`check_team_size`); ``policy.env.reset`` then draws from it. ``capability_change`` (as in
    :func:`evaluate_trained`) wraps ``policy.env`` in that online change.
    """
    from cashmarl.networks.agents import InputSpec, make_agent_network

    _change_key(capability_change)
    trained = load_run(run_dir, update=update)
    params = trained.seed_params(seed)
    teamset = resolve_eval_teams(trained.config, teams)
    check_team_size(trained.config, trained.network.spec.num_agents, teamset.team_size)
    env, _ = _eval_env(trained.config, teamset, capability_change)
    spec = InputSpec.from_env(env)
    network = trained.network if spec == trained.network.spec else make_agent_network(trained.network.config, spec)
    return LoadedPolicy(env, network, params, trained.config, seed)
