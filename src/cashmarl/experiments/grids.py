"""The paper's experiments as grids (algorithms x tasks x architecture variants x seeds), and the three budgets.

Every setting of ``cashmarl reproduce`` lives here, once. A run's config is built as the engine builds any config —
defaults -> the algorithm's paper preset (``cashmarl.training.config.build_config``) -> a CPU preset where the
algorithm module ships one (``PRESETS["cpu"]``, e.g. DAgger's) -> this module's budget and experiment overrides.

Budgets
  ``smoke``: tiny networks (hidden 8, hypernetwork 4), one or two updates, 2 seeds, 4 evaluation episodes, and a
  small default subset of each grid (:attr:`Experiment.smoke_subset`; widen it with ``--algos/--tasks/
  --architectures``). Checks the pipeline end to end in minutes on a laptop CPU; the numbers mean nothing.
  ``cpu``: every algorithm's ``cpu`` preset (``--preset cpu``, docs/learning.md): the paper's QMIX/MAPPO networks
  with CPU budgets (QMIX 3M Firefighting / 1.5M Mining, MAPPO 3M / 1M env steps, DAgger 10 iterations of 200
  episodes with CPU-sized networks), 3 seeds, 32 evaluation episodes. The env-step budget is equal across the
  architectures of a cell (the 128-wide baselines take about 3x longer per step than CASH).
  ``paper``: the paper's settings (presets), 10 seeds (QMIX, MAPPO) or 3 (DAgger), 32 evaluation episodes.

References:
  paper Table 1, Table "jaxmarl-scale", Table "scale-hyperparams", Figures ps-ablation, id-ablation, ln-ablation;
  docs/experiments.md (protocol and settings).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from cashmarl.tasks.registry import TaskTable
from cashmarl.training import config as config_lib

__all__ = [
    "BUDGETS",
    "ALGORITHMS",
    "VARIANTS",
    "METRICS",
    "EXPERIMENTS",
    "Variant",
    "Experiment",
    "Cell",
    "get_experiment",
    "check_budget",
    "select_cells",
    "train_config",
    "eval_episodes",
    "ALGORITHM_LABELS",
    "TASK_LABELS",
]

BUDGETS = ("smoke", "cpu", "paper")
ALGORITHMS = ("qmix", "mappo", "dagger")
ALGORITHM_LABELS = {"qmix": "QMIX", "mappo": "MAPPO", "dagger": "DAgger"}
TASK_LABELS = TaskTable(lambda entry: entry.label)  # each registered task's label (its registry entry)


@dataclasses.dataclass(frozen=True)
class Variant:
    """A row of a table: an architecture plus network overrides (e.g. CASH without LayerNorm)."""

    name: str
    architecture: str
    label: str
    network: tuple[tuple[str, Any], ...] = ()


VARIANTS = {
    "rnn-imp": Variant("rnn-imp", "rnn-imp", "RNN-IMP"),
    "rnn-exp": Variant("rnn-exp", "rnn-exp", "RNN-EXP"),
    "cash": Variant("cash", "cash", "CASH"),
    "rnn-id": Variant("rnn-id", "rnn-id", "RNN-ID"),
    "indv": Variant("indv", "indv", "INDV"),
    # Paper appendix "Layer normalization is crucial to CASH": LayerNorm removed from the Hyper Adapter.
    "cash-no-ln": Variant("cash-no-ln", "cash", "CASH w/o LN", (("layer_norm", False),)),
}

METRICS = {
    # table column -> (team set evaluated, metric of cashmarl.evaluation.evaluate)
    "ID success": ("train", "success"),
    "OOD success": ("test", "success"),
    "OOD SND": ("test", "snd"),
    "ID SND": ("train", "snd"),
    "ID return": ("train", "team_return"),
    "OOD return": ("test", "team_return"),
}
"""Table columns; ID = the run's training teams (each seed's own team for fixed-team runs), OOD = the test teams."""


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One paper experiment.

    Attributes:
      name: CLI name; title: heading of the report.
      algorithms, tasks, variants: the grid.
      metrics: table columns (keys of :data:`METRICS`), repeated per task.
      curves: ``metrics.csv`` columns plotted as learning curves (those a run does not log are skipped).
      fixed_teams: train every variant on one fixed team per seed (the INDV setup, paper §"CASH vs INDV").
      num_agents, neighbours: team size / k-NN observation (the 12-robot experiment).
      smoke_subset: the part of the grid the ``smoke`` budget runs by default.
      note: what the paper reports for it.
    """

    name: str
    title: str
    algorithms: tuple[str, ...]
    tasks: tuple[str, ...]
    variants: tuple[str, ...]
    metrics: tuple[str, ...]
    curves: tuple[str, ...]
    smoke_subset: Mapping[str, tuple[str, ...]]
    fixed_teams: bool = False
    num_agents: int | None = None
    neighbours: int | None = None
    note: str = ""

    @property
    def needs_test_teams(self) -> bool:
        return any(METRICS[m][0] == "test" for m in self.metrics)


_CURVES = ("train/team_return", "eval_ood/success", "eval_ood/snd")
_CURVES_FIXED_TEAMS = ("train/team_return", "eval_id/success", "eval_id/snd")

EXPERIMENTS = {
    "table1": Experiment(
        name="table1",
        title="Table 1: success rates and SND (3-robot Firefighting, 4-robot Mining)",
        algorithms=("qmix", "mappo", "dagger"),
        tasks=("firefighting", "mining"),
        variants=("rnn-imp", "rnn-exp", "cash"),
        metrics=("ID success", "OOD success", "OOD SND"),
        curves=_CURVES,
        smoke_subset={"tasks": ("firefighting",), "variants": ("rnn-imp", "cash")},
        note="Paper Table 1.",
    ),
    "indv": Experiment(
        name="indv",
        title="CASH vs INDV (individual networks), one fixed team per seed",
        algorithms=("qmix", "mappo"),
        tasks=("firefighting", "mining"),
        variants=("indv", "cash"),
        metrics=("ID return", "ID success", "ID SND"),
        curves=_CURVES_FIXED_TEAMS,
        smoke_subset={"algorithms": ("qmix",), "tasks": ("firefighting",)},
        fixed_teams=True,
        note="Paper Figure ps-ablation (returns and SND curves; INDV cannot be evaluated on unseen robots).",
    ),
    "rnn-id": Experiment(
        name="rnn-id",
        title="CASH vs RNN-ID vs INDV, one fixed team per seed",
        algorithms=("qmix",),
        tasks=("firefighting", "mining"),
        variants=("indv", "rnn-id", "cash"),
        metrics=("ID return", "ID success", "ID SND"),
        curves=_CURVES_FIXED_TEAMS,
        smoke_subset={"tasks": ("firefighting",), "variants": ("rnn-id", "cash")},
        fixed_teams=True,
        note="Paper Figure id-ablation (QMIX only, as the reference code).",
    ),
    "layernorm": Experiment(
        name="layernorm",
        title="LayerNorm ablation: CASH with and without LayerNorm in the Hyper Adapter",
        algorithms=("qmix", "mappo", "dagger"),
        tasks=("firefighting", "mining"),
        variants=("cash", "cash-no-ln"),
        metrics=("ID return", "ID success", "OOD success"),
        curves=("train/team_return", "eval_ood/team_return", "eval_ood/success"),
        smoke_subset={"algorithms": ("qmix",), "tasks": ("firefighting",)},
        note="Paper Figure ln-ablation (training returns).",
    ),
    "scale": Experiment(
        name="scale",
        title="12-robot teams (3 nearest teammates observed)",
        algorithms=("qmix", "mappo"),
        tasks=("firefighting", "mining"),
        variants=("rnn-imp", "rnn-exp", "cash"),
        metrics=("ID success", "OOD success", "OOD SND"),
        curves=_CURVES,
        smoke_subset={"algorithms": ("qmix",), "tasks": ("mining",), "variants": ("cash",)},
        num_agents=12,
        neighbours=3,
        note="Paper Table jaxmarl-scale (its SND used the reference code's broken 12-robot SND).",
    ),
}

# ----------------------------------------------------------------------------------------------------------------
# Budgets: one place for every number

_SMOKE_COMMON = {
    "network": {"hidden_dim": 8, "hyper_hidden_dim": 4},
    "run": {"num_seeds": 2, "eval_episodes": 4, "eval_interval": 0, "checkpoint_interval": 0, "progress": False,
            "tensorboard": False},
}
_SMOKE_ALGORITHM = {
    "qmix": {"algorithm": {"num_envs": 4, "buffer_size": 16, "batch_size": 4}, "run": {"total_timesteps": 400}},
    "mappo": {"algorithm": {"num_envs": 4, "update_epochs": 1, "num_minibatches": 2}, "run": {"total_timesteps": 400}},
    # One DAgger iteration of 4 episodes after 4 expert episodes; total_timesteps = iterations x 4 x 50.
    "dagger": {
        "algorithm": {"iterations": 1, "num_envs": 4, "initial_trajectories": 4, "trajectories_per_iteration": 4,
                      "buffer_size": 16, "updates_per_iteration": 2, "batch_size": 4},
        "run": {"total_timesteps": 200},
    },
}
_CPU_COMMON = {"run": {"num_seeds": 3, "eval_episodes": 32, "checkpoint_interval": 0}}
_PAPER_SEEDS = {"qmix": 10, "mappo": 10, "dagger": 3}

# Paper Table "scale-hyperparams": learning rates of the 12-robot runs.
_SCALE_LEARNING_RATES = {
    ("qmix", "firefighting"): {"cash": 0.003, "rnn": 0.003},
    ("mappo", "firefighting"): {"cash": 0.0003, "rnn": 0.001},
    ("qmix", "mining"): {"cash": 0.003, "rnn": 0.003},
    ("mappo", "mining"): {"cash": 0.0005, "rnn": 0.0005},
}

_EVAL_EPISODES = {"smoke": 4, "cpu": 32, "paper": 32}


def eval_episodes(budget: str) -> int:
    """Greedy episodes per seed and team set for the report's tables (paper: 32)."""
    return _EVAL_EPISODES[check_budget(budget)]


def check_budget(budget: str) -> str:
    if budget not in BUDGETS:
        raise ValueError(f"unknown budget {budget!r}; choose one of {', '.join(BUDGETS)}")
    return budget


def get_experiment(name: str) -> Experiment:
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; choose one of {', '.join(EXPERIMENTS)}")
    return EXPERIMENTS[name]


@dataclasses.dataclass(frozen=True)
class Cell:
    """One configuration of a grid (all its seeds train together in one run folder)."""

    experiment: str
    algo: str
    task: str
    variant: Variant

    @property
    def name(self) -> str:
        return f"{self.algo}-{self.task}-{self.variant.name}"


def _choose(what: str, requested, allowed: tuple[str, ...]) -> tuple[str, ...]:
    if requested is None:
        return allowed
    requested = tuple(requested)
    bad = [r for r in requested if r not in allowed]
    if bad:
        raise ValueError(f"{what} {bad[0]!r} is not part of this experiment; choose from {', '.join(allowed)}")
    if not requested:
        raise ValueError(f"no {what} selected; choose from {', '.join(allowed)}")
    return tuple(a for a in allowed if a in requested)


def select_cells(experiment: Experiment, budget: str, *, algorithms=None, tasks=None, variants=None) -> list[Cell]:
    """The cells to run: the whole grid, or for ``smoke`` its :attr:`Experiment.smoke_subset`, narrowed (or, for
    smoke, widened) by the explicit selections. Raises ValueError for a selection outside the grid."""
    check_budget(budget)
    subset = experiment.smoke_subset if budget == "smoke" else {}
    algorithms = _choose("algorithm", algorithms if algorithms is not None else subset.get("algorithms"),
                         experiment.algorithms)
    tasks = _choose("task", tasks if tasks is not None else subset.get("tasks"), experiment.tasks)
    variants = _choose("architecture", variants if variants is not None else subset.get("variants"),
                       experiment.variants)
    return [
        Cell(experiment.name, algo, task, VARIANTS[variant])
        for algo in algorithms
        for task in tasks
        for variant in variants
    ]


def _algorithm_cpu_preset(algo: str, task: str, architecture: str) -> dict:
    """The algorithm's registered ``"cpu"`` preset (``--preset cpu``), if it has one, for this setting."""
    cpu = config_lib.algorithm_entry(algo).presets.get("cpu")
    return dict(cpu(task, architecture)) if cpu else {}


def _experiment_overrides(experiment: Experiment, cell: Cell, budget: str) -> dict:
    overrides: dict = {}
    task: dict = {}
    if experiment.fixed_teams:
        task["team_sampling"] = "fixed-per-seed"
    if experiment.num_agents is not None:
        task["num_agents"] = experiment.num_agents
    if experiment.neighbours is not None:
        task["neighbours"] = experiment.neighbours
    if task:
        overrides["task"] = task
    if cell.variant.network:
        overrides["network"] = dict(cell.variant.network)
    if experiment.num_agents is not None and experiment.num_agents >= 12 and budget != "smoke":
        # The 12-robot runs' widths and learning rates (paper Table "scale-hyperparams").
        widths = config_lib.paper_network_widths(cell.algo, cell.task, cell.variant.architecture, experiment.num_agents)
        overrides = config_lib.deep_merge(overrides, {"network": widths})
        lr = _SCALE_LEARNING_RATES[(cell.algo, cell.task)]["cash" if cell.variant.architecture == "cash" else "rnn"]
        lr_keys = {"qmix": {"lr": lr}, "mappo": {"actor_lr": lr, "critic_lr": lr}}[cell.algo]
        overrides = config_lib.deep_merge(overrides, {"algorithm": lr_keys})
    return overrides


def train_config(cell: Cell, budget: str, *, num_seeds: int | None = None) -> config_lib.TrainConfig:
    """The resolved TrainConfig of a cell under a budget (``num_seeds`` overrides the budget's seed count)."""
    check_budget(budget)
    experiment = get_experiment(cell.experiment)
    architecture = cell.variant.architecture
    if budget == "smoke":
        overrides = config_lib.deep_merge(_SMOKE_COMMON, _SMOKE_ALGORITHM[cell.algo])
    elif budget == "cpu":
        overrides = config_lib.deep_merge(_algorithm_cpu_preset(cell.algo, cell.task, architecture), _CPU_COMMON)
    else:
        overrides = {"run": {"num_seeds": _PAPER_SEEDS[cell.algo], "eval_episodes": 32}}
    overrides = config_lib.deep_merge(overrides, _experiment_overrides(experiment, cell, budget))
    if num_seeds is not None:
        if isinstance(num_seeds, bool) or not isinstance(num_seeds, int) or num_seeds < 1:
            raise ValueError(f"--seeds {num_seeds!r} must be a positive integer")
        overrides = config_lib.deep_merge(overrides, {"run": {"num_seeds": num_seeds}})
    return config_lib.build_config(cell.algo, cell.task, architecture, overrides=overrides, preset=True)
