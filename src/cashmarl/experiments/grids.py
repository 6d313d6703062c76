"""The paper's experiments as grids (algorithms x tasks x architecture variants x seeds), and the three budgets.

Every setting of ``cashmarl reproduce`` lives here, once. A run's config is built as the engine builds any config —
defaults -> the algorithm's paper preset (``cashmarl.training.config.build_config``) -> a CPU preset where the
algorithm module ships one (``PRESETS["cpu"]``, e.g. DAgger's) -> this module's budget and experiment overrides.

Budgets
  ``smoke``: tiny networks (hidden 8, hypernetwork 4), one or two updates, 2 seeds, 4 evaluation episodes, and a
  small default subset of each grid (:attr:`Experiment.smoke_subset`; widen it with ``--algos/--tasks/
  --architectures``). Checks the pipeline end to end in minutes on a laptop CPU; the numbers mean nothing.
  ``cpu``: every algorithm's ``cpu`` preset (``--preset cpu``, docs/learning.md): the paper's QMIX/MAPPO networks
  with CPU budgets (QMIX 3M Firefighting / 3M Mining, MAPPO 3M / 1M env steps, DAgger 10 iterations of 200
  episodes with CPU-sized networks), 3 seeds, 32 evaluation episodes. The env-step budget is equal across the
  architectures of a cell (the 128-wide baselines take about 3x longer per step than CASH).
  ``paper``: the paper's settings (presets), 10 seeds (QMIX, MAPPO) or 3 (DAgger), 32 evaluation episodes.
  An experiment may change a budget's seeds, evaluation episodes and run settings (:attr:`Experiment.budgets`): the
  Robotarium experiments use the paper's 3 seeds and 500 (12 robots: 17) evaluation episodes per seed.

Robotarium experiments
  ``robotarium``, ``online-cap`` and ``zero-shot-12`` train the *same* cells (Material Transport, Predator
  Capture Prey x RNN-IMP, RNN-EXP, CASH on 4-robot teams observing their 3 nearest teammates; the paper's QMIX under
  ``smoke`` and ``paper``, DAgger under ``cpu``, any one of them with ``--algos``) and differ only in how
  the final checkpoints are evaluated (:class:`Condition`: the training teams; the same with the paper's Failure or
  Battery Drain; 12-robot teams). Run into one ``--out`` folder, the second and third reuse the first's runs.

References:
  paper Table 1, Table "jaxmarl-scale", Table "scale-hyperparams", Figures ps-ablation, id-ablation, ln-ablation,
  Tables "sim2real", "online-cap" and "marbler-scale"; docs/experiments.md (protocol and settings).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from cashmarl.tasks.registry import TaskTable
from cashmarl.training import config as config_lib

__all__ = [
    "BUDGETS",
    "CONDITIONS",
    "COMPLETION",
    "HIGHER_IS_BETTER",
    "Condition",
    "metric_of",
    "experiment_conditions",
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


@dataclasses.dataclass(frozen=True)
class Condition:
    """How a cell's final checkpoint is evaluated.

    Attributes:
      name: key of the evaluation in ``DIR/evals/<cell>.json``; label: its row label in the tables.
      teams: the run's ``"train"`` or ``"test"`` team set.
      num_agents: team size; None = the trained size (another size needs the k-nearest observation:
        :func:`cashmarl.evaluation.evaluate.check_team_size`).
      capability_change: the paper's online change applied during every episode (``"failure"`` or
        ``"battery_drain"``: :func:`cashmarl.tasks.capability_changes.paper_change`), or None.
    """

    name: str
    label: str
    teams: str = "train"
    num_agents: int | None = None
    capability_change: str | None = None


CONDITIONS = {
    "train": Condition("train", "Training teams"),
    "test": Condition("test", "Test teams", teams="test"),
    # Paper Table "online-cap": trained without changes, deployed zero-shot under them.
    "battery_drain": Condition("battery_drain", "Battery Drain", capability_change="battery_drain"),
    "failure": Condition("failure", "Failure", capability_change="failure"),
    # Paper Table "marbler-scale": 4-robot policies on 12-robot teams (doubled material / prey).
    "zero-shot-12": Condition("zero-shot-12", "Zero-Shot (4 → 12)", num_agents=12),
}

COMPLETION = "task_completion"
"""Metric placeholder resolved per task to its ``completion_metric`` (:func:`metric_of`)."""

METRICS = {
    # table column -> (condition evaluated, metric of cashmarl.evaluation.evaluate); condition None = every one of
    # the experiment's Experiment.conditions (a row group of the table)
    "ID success": ("train", "success"),
    "OOD success": ("test", "success"),
    "OOD SND": ("test", "snd"),
    "ID SND": ("train", "snd"),
    "ID return": ("train", "team_return"),
    "OOD return": ("test", "team_return"),
    # The Robotarium tables: the paper's "Reward" is the sum of every robot's rewards over the episode (our
    # team_return), "Makespan" the episode length, "Collisions" collisions per episode (0 or 1: a collision ends the
    # episode), "Task completion" the fraction of material delivered / prey captured.
    "Reward": (None, "team_return"),
    "Makespan": (None, "makespan"),
    "Collisions": (None, "collision"),
    "Task completion": (None, COMPLETION),
}
"""Table columns; ID = the run's training teams (each seed's own team for fixed-team runs), OOD = the test teams."""

HIGHER_IS_BETTER = {"ID success": True, "OOD success": True, "ID return": True, "OOD return": True, "Reward": True,
                    "Makespan": False, "Collisions": False, "Task completion": True}
"""Which way each column improves (the paper's arrows); SND has no better direction."""


def metric_of(metric: str, task: str) -> str:
    """The evaluation metric of a :data:`METRICS` entry for ``task`` (:data:`COMPLETION` becomes the task's
    ``completion_metric``, e.g. Material Transport's ``material_delivered``); one-line ValueError if it has none."""
    if metric != COMPLETION:
        return metric
    from cashmarl.tasks.registry import task_entry

    completion = task_entry(task).completion_metric
    if completion is None:
        raise ValueError(f"task {task!r} declares no completion_metric, so it has no 'Task completion' column")
    return completion


def _default_algorithms(experiment: "Experiment", budget: str) -> tuple[str, ...] | None:
    """The algorithms a budget trains when ``--algos`` is not given (None: all of the grid's)."""
    if budget == "smoke" and "algorithms" in experiment.smoke_subset:
        return tuple(experiment.smoke_subset["algorithms"])
    chosen = experiment.budgets.get(budget, {}).get("algorithms")
    return None if chosen is None else tuple(chosen)


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One paper experiment.

    Attributes:
      name: CLI name; title: heading of the report.
      algorithms, tasks, variants: the grid.
      metrics: table columns (keys of :data:`METRICS`), repeated per task.
      curves: ``metrics.csv`` columns plotted as learning curves (those a run does not log are skipped); an
        ``…/snd`` curve turns on ``run.eval_snd`` in every cell.
      fixed_teams: train every variant on one fixed team per seed (the INDV setup, paper §"CASH vs INDV").
      num_agents, neighbours: team size / k-NN observation (the 12-robot experiment; the Robotarium experiments train
        4-robot teams observing their 3 nearest teammates, so that the same policies run on 12 robots).
      smoke_subset: the part of the grid the ``smoke`` budget runs by default.
      note: what the paper reports for it.
      conditions: the :data:`CONDITIONS` under which the metric columns whose condition is None are evaluated; each
        is a group of rows (record key ``condition``).
      rows, columns: record keys (``algorithm``, ``task``, ``condition``, ``architecture``, ``metric``) forming the
        table's rows and columns, the paper's layout.
      paper: the paper's numbers, ``{(algorithm, condition, task, variant, column): (mean, std)}``, shown beside
        ours; paper_spread: what the paper's ± is (the report says it). paper_params: the paper's parameter counts,
        ``{(task, variant): "162K"}``.
      budgets: per budget, ``{"seeds": S, "episodes": E, "overrides": {...}, "algorithm_overrides": {algo: {...}},
        "algorithms": (...)}`` replacing the budget's seeds, report evaluation episodes per seed, adding config
        overrides (those of ``algorithm_overrides[algo]`` on top, for that algorithm's cells only), and choosing the
        algorithms the budget trains by default (``--algos`` picks others of :attr:`algorithms`). An experiment whose
        layout has no ``algorithm`` key tables one algorithm at a time, so every budget must then default to one.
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
    conditions: tuple[str, ...] = ()
    rows: tuple[str, ...] = ("algorithm", "architecture")
    columns: tuple[str, ...] = ("task", "metric")
    paper: Mapping[tuple[str, str, str, str, str], tuple[float, float]] = dataclasses.field(default_factory=dict)
    paper_spread: str = "the standard deviation over its evaluation episodes (pooled over seeds)"
    paper_params: Mapping[tuple[str, str], str] = dataclasses.field(default_factory=dict)
    budgets: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        for budget, own in self.budgets.items():
            unknown = sorted(set(own.get("algorithm_overrides", {})) - set(self.algorithms))
            if unknown:
                raise ValueError(f"experiment {self.name!r}: budget {budget!r} overrides algorithm {unknown[0]!r}, "
                                 f"which it does not train; choose among {', '.join(self.algorithms)}")
        needs = any(METRICS[m][0] is None for m in self.metrics)
        if needs != bool(self.conditions):
            raise ValueError(f"experiment {self.name!r}: conditions are needed exactly when a metric column has none")
        used = self.rows + self.columns
        one_algorithm = len(self.algorithms) == 1 or all(
            len(_default_algorithms(self, budget) or self.algorithms) == 1 for budget in BUDGETS)
        single = {"algorithm": one_algorithm, "task": len(self.tasks) == 1,
                  "condition": len(self.conditions) <= 1, "architecture": False, "metric": False}
        if len(set(used)) != len(used) or not set(used) <= set(single):
            raise ValueError(f"experiment {self.name!r}: rows + columns must be distinct keys of {tuple(single)}")
        left_out = [key for key in single if key not in used and not single[key]]
        if left_out:
            raise ValueError(f"experiment {self.name!r}: {left_out[0]!r} has several values, so it must be a row or "
                             "column key")

    @property
    def paper_algorithms(self) -> tuple[str, ...]:
        """The algorithms the paper's numbers (:attr:`paper`) are of, in grid order."""
        return tuple(a for a in ALGORITHMS if any(key[0] == a for key in self.paper))

    @property
    def needs_test_teams(self) -> bool:
        return "test" in experiment_conditions(self)


def experiment_conditions(experiment: Experiment) -> tuple[str, ...]:
    """Every condition the experiment's cells are evaluated under, in table order."""
    named = [METRICS[m][0] for m in experiment.metrics]
    return tuple(dict.fromkeys([c for c in named if c is not None] + list(experiment.conditions)))


_CURVES = ("train/team_return", "eval_ood/success", "eval_ood/snd")
_CURVES_FIXED_TEAMS = ("train/team_return", "eval_id/success", "eval_id/snd")

# Paper Table 1 (tab:success_rates): ID success, OOD success, OOD SND per algorithm, task and architecture; ± over
# seeds (QMIX and MAPPO 10, DAgger 3).
_TABLE1_COLUMNS = ("ID success", "OOD success", "OOD SND")
_PAPER_TABLE1 = {
    ("qmix", "firefighting"): {"rnn-imp": ("0.54 ± 0.28", "0.49 ± 0.22", "0.00 ± 0.00"),
                               "rnn-exp": ("0.97 ± 0.05", "0.56 ± 0.26", "0.15 ± 0.07"),
                               "cash": ("0.96 ± 0.10", "0.67 ± 0.09", "0.28 ± 0.03")},
    ("qmix", "mining"): {"rnn-imp": ("0.79 ± 0.08", "0.63 ± 0.12", "0.00 ± 0.00"),
                         "rnn-exp": ("0.98 ± 0.03", "0.83 ± 0.15", "0.07 ± 0.00"),
                         "cash": ("1.00 ± 0.00", "0.88 ± 0.12", "0.16 ± 0.01")},
    ("mappo", "firefighting"): {"rnn-imp": ("0.21 ± 0.20", "0.15 ± 0.14", "0.00 ± 0.00"),
                                "rnn-exp": ("0.71 ± 0.30", "0.43 ± 0.27", "0.64 ± 0.03"),
                                "cash": ("0.71 ± 0.43", "0.68 ± 0.17", "0.58 ± 0.03")},
    ("mappo", "mining"): {"rnn-imp": ("0.61 ± 0.24", "0.43 ± 0.17", "0.00 ± 0.00"),
                          "rnn-exp": ("1.00 ± 0.00", "0.74 ± 0.11", "0.18 ± 0.03"),
                          "cash": ("0.98 ± 0.04", "0.83 ± 0.12", "0.22 ± 0.06")},
    ("dagger", "firefighting"): {"rnn-imp": ("0.08 ± 0.14", "0.00 ± 0.00", "0.00 ± 0.00"),
                                 "rnn-exp": ("0.17 ± 0.14", "0.08 ± 0.14", "0.02 ± 0.00"),
                                 "cash": ("1.00 ± 0.00", "0.92 ± 0.14", "0.08 ± 0.01")},
    ("dagger", "mining"): {"rnn-imp": ("0.00 ± 0.00", "0.07 ± 0.08", "0.00 ± 0.00"),
                           "rnn-exp": ("0.35 ± 0.10", "0.30 ± 0.10", "0.03 ± 0.00"),
                           "cash": ("0.88 ± 0.11", "0.83 ± 0.10", "0.06 ± 0.00")},
}


def _paper_table(rows: dict, algorithm: str) -> dict:
    """``{(condition, task, variant): {column: "mean ± std"}}`` -> ``{(algorithm, condition, task, variant,
    column): (m, s)}``."""
    table = {}
    for (condition, task, variant), columns in rows.items():
        for column, text in columns.items():
            mean, std = (float(part) for part in text.split("±"))
            table[(algorithm, condition, task, variant, column)] = (mean, std)
    return table


def _table1_paper() -> dict:
    """Paper Table 1 as :attr:`Experiment.paper` entries (a column's condition is its METRICS entry's)."""
    table = {}
    for (algorithm, task), variants in _PAPER_TABLE1.items():
        rows: dict = {}
        for variant, texts in variants.items():
            for column, text in zip(_TABLE1_COLUMNS, texts):
                rows.setdefault((METRICS[column][0], task, variant), {})[column] = text
        table.update(_paper_table(rows, algorithm))
    return table


EXPERIMENTS = {
    "table1": Experiment(
        name="table1",
        title="Table 1: success rates and SND (3-robot Firefighting, 4-robot Mining)",
        algorithms=("qmix", "mappo", "dagger"),
        tasks=("firefighting", "mining"),
        variants=("rnn-imp", "rnn-exp", "cash"),
        metrics=_TABLE1_COLUMNS,
        curves=_CURVES,
        smoke_subset={"tasks": ("firefighting",), "variants": ("rnn-imp", "cash")},
        note="Paper Table 1.",
        paper=_table1_paper(),
        paper_spread="the standard deviation over its seeds (QMIX and MAPPO 10, DAgger 3)",
        # The cpu budget takes hours (docs/experiments.md): a checkpoint every 1M env steps (one of QMIX RNN-IMP
        # Firefighting's, 3 seeds with their replay buffers, is ~100 MB), so an interrupted run resumes close to where
        # it stopped. DAgger's cells are 100k-160k env steps but take ~45 min each on a slow CPU: a checkpoint after
        # every update, i.e. every DAgger iteration (~15 MB for 3 seeds), as its presets have.
        budgets={"cpu": {"overrides": {"run": {"checkpoint_interval": 1_000_000}},
                         "algorithm_overrides": {"dagger": {"run": {"checkpoint_interval": 1}}}}},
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



def _robotarium_rows(condition: str, values: dict) -> dict:
    """The paper's Reward / Makespan / Collisions (or Task completion) per task and variant for one condition."""
    rows = {}
    for (task, variant), numbers in values.items():
        columns = ("Task completion",) if len(numbers) == 1 else ("Reward", "Makespan", "Collisions")
        rows[(condition, task, variant)] = dict(zip(columns, numbers))
    return rows


_MT, _PCP = "material_transport", "predator_capture_prey"
# Paper Table "sim2real", simulation columns (3 seeds x 500 episodes; ± = std over the pooled episodes).
_PAPER_SIM = _robotarium_rows("train", {
    (_MT, "rnn-imp"): ("2.32 ± 11.86", "63.85 ± 12.41", "0.03 ± 0.17"),
    (_MT, "rnn-exp"): ("12.94 ± 8.21", "53.59 ± 13.10", "0.02 ± 0.13"),
    (_MT, "cash"): ("14.84 ± 7.91", "49.79 ± 12.87", "0.01 ± 0.12"),
    (_PCP, "rnn-imp"): ("64.65 ± 31.923", "79.72 ± 6.29", "0.03 ± 0.18"),
    (_PCP, "rnn-exp"): ("61.05 ± 30.54", "79.60 ± 6.75", "0.03 ± 0.17"),
    (_PCP, "cash"): ("89.21 ± 33.54", "76.86 ± 9.28", "0.02 ± 0.13"),
})
# Paper Table "online-cap" (simulation).
_PAPER_ONLINE = {
    **_robotarium_rows("battery_drain", {
        (_MT, "rnn-imp"): ("-0.39 ± 11.98", "66.79 ± 9.43", "0.03 ± 0.18"),
        (_MT, "rnn-exp"): ("9.18 ± 8.55", "60.01 ± 12.42", "0.02 ± 0.13"),
        (_MT, "cash"): ("11.26 ± 7.91", "56.87 ± 13.29", "0.01 ± 0.12"),
        (_PCP, "rnn-imp"): ("61.09 ± 31.51", "79.93 ± 5.97", "0.03 ± 0.18"),
        (_PCP, "rnn-exp"): ("57.02 ± 29.90", "79.82 ± 6.53", "0.03 ± 0.17"),
        (_PCP, "cash"): ("82.56 ± 34.25", "77.75 ± 8.85", "0.03 ± 0.17"),
    }),
    **_robotarium_rows("failure", {
        (_MT, "rnn-imp"): ("0.11 ± 11.72", "65.73 ± 11.16", "0.03 ± 0.17"),
        (_MT, "rnn-exp"): ("9.84 ± 9.22", "57.77 ± 13.69", "0.02 ± 0.12"),
        (_MT, "cash"): ("11.74 ± 8.88", "54.77 ± 14.34", "0.02 ± 0.12"),
        (_PCP, "rnn-imp"): ("56.28 ± 30.53", "79.95 ± 6.02", "0.03 ± 0.18"),
        (_PCP, "rnn-exp"): ("51.10 ± 29.45", "79.95 ± 6.56", "0.03 ± 0.16"),
        (_PCP, "cash"): ("69.89 ± 34.21", "78.95 ± 7.66", "0.02 ± 0.15"),
    }),
}
# Paper Table "marbler-scale" (50 episodes across 3 seeds).
_PAPER_12 = _robotarium_rows("zero-shot-12", {
    (_MT, "rnn-imp"): ("0.45 ± 0.39",), (_MT, "rnn-exp"): ("0.32 ± 0.39",), (_MT, "cash"): ("0.67 ± 0.40",),
    (_PCP, "rnn-imp"): ("0.67 ± 0.21",), (_PCP, "rnn-exp"): ("0.58 ± 0.25",), (_PCP, "cash"): ("0.68 ± 0.21",),
})
# Paper Table "sim2real", "# Parameters".
_PAPER_PARAMS = {(_MT, "rnn-imp"): "401K", (_MT, "rnn-exp"): "401K", (_MT, "cash"): "162K",
                 (_PCP, "rnn-imp"): "402K", (_PCP, "rnn-exp"): "402K", (_PCP, "cash"): "164K"}
# The paper: 3 training seeds; 500 evaluation episodes per seed (12 robots: 50 across 3 seeds). The cpu budget
# checkpoints every 100k env steps so that a killed run loses little.
# The paper trains these cells with QMIX (the `paper` budget and `smoke` do too). At a CPU budget QMIX does not learn
# these tasks (300k env steps: the time penalty only, docs/robotarium.md) while DAgger, imitating the tasks' experts,
# does in a few minutes, so the `cpu` budget trains DAgger by default; `--algos qmix` runs QMIX's cpu preset instead.
_ROBOTARIUM_BUDGETS = {"cpu": {"episodes": 100, "algorithms": ("dagger",),
                               "overrides": {"run": {"checkpoint_interval": 100_000}}},
                       "paper": {"seeds": 3, "episodes": 500, "algorithms": ("qmix",)}}
_ROBOTARIUM_GRID = dict(algorithms=("qmix", "dagger"), tasks=(_MT, _PCP), variants=("rnn-imp", "rnn-exp", "cash"),
                        curves=("train/team_return", "eval_id/team_return", "eval_id/makespan"), neighbours=3,
                        smoke_subset={"algorithms": ("qmix",), "variants": ("cash",)}, paper_params=_PAPER_PARAMS)

EXPERIMENTS.update({
    "robotarium": Experiment(
        name="robotarium",
        title="Robotarium (simulation): reward, makespan and collisions (4-robot Material Transport and Predator "
              "Capture Prey)",
        metrics=("Reward", "Makespan", "Collisions"),
        conditions=("train",),
        rows=("task", "architecture"),
        columns=("metric",),
        paper=_paper_table(_PAPER_SIM, "qmix"),
        budgets=_ROBOTARIUM_BUDGETS,
        note="Paper Table \"sim2real\", simulation columns (the real-robot columns need the Robotarium: "
             "`cashmarl export`).",
        **_ROBOTARIUM_GRID,
    ),
    "online-cap": Experiment(
        name="online-cap",
        title="Online capability changes: Battery Drain and Failure, zero-shot (Material Transport, Predator "
              "Capture Prey)",
        metrics=("Reward", "Makespan", "Collisions"),
        conditions=("battery_drain", "failure"),
        rows=("condition", "architecture"),
        columns=("task", "metric"),
        paper=_paper_table(_PAPER_ONLINE, "qmix"),
        budgets=_ROBOTARIUM_BUDGETS,
        note="Paper Table \"online-cap\". The policies of `robotarium` (trained without changes), evaluated on the "
             "training sets with the paper's Failure / Battery Drain.",
        **_ROBOTARIUM_GRID,
    ),
    "zero-shot-12": Experiment(
        name="zero-shot-12",
        title="Zero-shot deployment of 4-robot policies on 12 robots: task completion",
        metrics=("Task completion",),
        conditions=("zero-shot-12",),
        rows=("condition", "architecture"),
        columns=("task", "metric"),
        paper=_paper_table(_PAPER_12, "qmix"),
        budgets={"cpu": {**_ROBOTARIUM_BUDGETS["cpu"], "episodes": 32},
                 "paper": {**_ROBOTARIUM_BUDGETS["paper"], "episodes": 17}},
        note="Paper Table \"marbler-scale\". The policies of `robotarium` on 12-robot teams (doubled material / "
             "prey, 3 nearest teammates observed).",
        **_ROBOTARIUM_GRID,
    ),
})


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


def eval_episodes(budget: str, experiment: Experiment | None = None) -> int:
    """Greedy episodes per seed and condition for the report's tables (paper: 32; the Robotarium experiments: 500,
    12 robots 17 — their :attr:`Experiment.budgets`)."""
    default = _EVAL_EPISODES[check_budget(budget)]
    return default if experiment is None else experiment.budgets.get(budget, {}).get("episodes", default)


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
    """The cells to run: the whole grid, or for ``smoke`` its :attr:`Experiment.smoke_subset` (and for any budget
    the algorithms it defaults to, ``budgets[budget]["algorithms"]``), narrowed (or widened) by the explicit
    selections. Raises ValueError for a selection outside the grid, or for several algorithms where the
    experiment's table has no algorithm rows or columns."""
    check_budget(budget)
    subset = experiment.smoke_subset if budget == "smoke" else {}
    algorithms = _choose("algorithm", algorithms if algorithms is not None else _default_algorithms(experiment, budget),
                         experiment.algorithms)
    if len(algorithms) > 1 and "algorithm" not in experiment.rows + experiment.columns:
        raise ValueError(f"experiment {experiment.name!r} tables one algorithm at a time; choose one of "
                         f"{', '.join(algorithms)} with --algos")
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
    if any(curve.endswith("/snd") for curve in experiment.curves):
        overrides["run"] = {"eval_snd": True}  # the SND curve needs SND at every periodic evaluation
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
    own = experiment.budgets.get(budget, {})
    if "seeds" in own:
        overrides = config_lib.deep_merge(overrides, {"run": {"num_seeds": own["seeds"]}})
    overrides = config_lib.deep_merge(overrides, own.get("overrides", {}))
    overrides = config_lib.deep_merge(overrides, own.get("algorithm_overrides", {}).get(cell.algo, {}))
    overrides = config_lib.deep_merge(overrides, _experiment_overrides(experiment, cell, budget))
    if num_seeds is not None:
        if isinstance(num_seeds, bool) or not isinstance(num_seeds, int) or num_seeds < 1:
            raise ValueError(f"--seeds {num_seeds!r} must be a positive integer")
        overrides = config_lib.deep_merge(overrides, {"run": {"num_seeds": num_seeds}})
    return config_lib.build_config(cell.algo, cell.task, architecture, overrides=overrides, preset=True)
