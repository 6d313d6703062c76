"""Typed, frozen training configuration: sections, presets, overrides and validation.

A run is described by one :class:`TrainConfig` with five sections:

* ``task``      — :class:`TaskConfig` (which task, which teams, how teams are drawn),
* ``network``   — :class:`NetworkConfig` (architecture and widths of the agent network),
* ``algorithm`` — the registered algorithm's own frozen dataclass (e.g. ``QMIXConfig``),
* ``run``       — :class:`RunConfig` (seeds, budget, evaluation, checkpoints, logging),
* ``algo``      — the algorithm's registered name.

Every field has a docstring right under it; :func:`describe_fields` turns them into the ``--help`` text. A config is
built as *defaults → paper preset (algo × task × architecture) → user overrides* and validated completely (unknown
key, wrong type, impossible combination) before anything is compiled; every problem is one ``ValueError`` line.

Algorithms plug in through :func:`register_algorithm` (config class, builder, presets, checks); the built-in ones
(``qmix``, ``mappo``, ``dagger``) are imported on demand by module name so this module does not import the
algorithms layer.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import inspect
import math
import textwrap
import types
import typing
from dataclasses import dataclass, field, fields, is_dataclass, replace
from typing import Any, Callable, Literal, Mapping

import yaml

from cashmarl import io as cashmarl_io

TEAM_SAMPLING = ("resample", "fixed-per-seed")


@dataclass(frozen=True)
class TaskConfig:
    """Which task to train on and how its robot teams are drawn."""

    name: str = "firefighting"
    """Task name, as for ``cashmarl.make``: firefighting, mining or a task added with ``cashmarl.register_task``."""
    num_agents: int | None = None
    """Robots per team; None = the task's default (3 Firefighting, 4 Mining). 12 selects the large-team variant."""
    neighbours: int | None = None
    """Observe only the k nearest teammates (the 12-robot variants use 3); None = observe every teammate."""
    train_teams: str = "train"
    """Team set for training and in-distribution (ID) evaluation: 'train', 'test' or a path to a team YAML file."""
    test_teams: str = "test"
    """Team set for out-of-distribution (OOD) evaluation: 'test', 'train' or a path to a team YAML file."""
    validation_teams: str = ""
    """Team set for a third greedy evaluation (``eval_val/*`` beside ``eval_id/*`` and ``eval_ood/*``): 'validation'
    (teams drawn with the paper's test-team generator under another seed; docs/teams.md), a split name or a team
    YAML path; '' = none. Choose checkpoints (``run.select_metric``) and settings on it, not on the test teams."""
    team_sampling: Literal["resample", "fixed-per-seed"] = "resample"
    """'resample': every training episode draws a team from train_teams; 'fixed-per-seed': each seed draws one team
    from train_teams once and trains on it only (the paper's INDV and RNN-ID; docs/deviations.md, teams T5)."""


@dataclass(frozen=True)
class NetworkConfig:
    """The agent network (cashmarl.networks); None widths mean the paper's width for the algorithm and task
    (the algorithm's registered ``network`` preset, see :func:`reference_config`), and presets write the value."""

    architecture: str = "cash"
    """cash (capability-aware shared hypernetwork), rnn-exp (capabilities as inputs), rnn-imp (capabilities zeroed),
    rnn-id (one-hot robot index instead of capabilities), indv (one network per robot, no sharing)."""
    hidden_dim: int | None = None
    """Width of the encoder and GRU; None = paper (QMIX: CASH 64, RNN baselines 128)."""
    hyper_hidden_dim: int | None = None
    """Width of CASH's hypernetwork hidden layers; None = paper (QMIX 32). Ignored by the RNN baselines."""
    layer_norm: bool = True
    """LayerNorm in CASH's hypernetworks (paper default; the LN ablation turns it off)."""
    hyper_init_scale: float = 0.2
    """Orthogonal init scale of CASH's weight hypernetwork (paper QMIX CASH: 0.2)."""
    bias_hyper_init: Literal["context", "reference"] = "context"
    """CASH bias hypernetwork init: 'context' (input-conditioned bias, starts at 0) or 'reference' (all-zero init:
    a learned constant bias, as the reference code; docs/deviations.md, networks)."""
    indv_inputs: Literal["rnn-exp", "rnn-imp", "rnn-id"] = "rnn-exp"
    """What each INDV robot network sees: capabilities (rnn-exp), zeros (rnn-imp) or one-hot slot IDs (rnn-id)."""


def agent_network_config(config: "TrainConfig"):
    """The :class:`cashmarl.networks.agents.AgentNetworkConfig` of a training config: the paper's network for
    ``config.algo`` × architecture × task (head, generated layer, init scales), with this section's fields."""
    net = config.network
    overrides = dict(
        layer_norm=net.layer_norm,
        hyper_init_scale=net.hyper_init_scale,
        bias_hyper_init=net.bias_hyper_init,
        indv_inputs=net.indv_inputs,
    )
    if net.hidden_dim is not None:
        overrides["hidden_dim"] = net.hidden_dim
    if net.hyper_hidden_dim is not None:
        overrides["hyper_hidden_dim"] = net.hyper_hidden_dim
    return reference_config(
        config.algo, net.architecture, task=config.task.name, num_agents=config.task.num_agents, **overrides
    )


def reference_config(algorithm: str, architecture, *, task: str = "firefighting", num_agents: int | None = None,
                     faithful: bool = False, **overrides):
    """The paper's agent network for an algorithm, architecture and task: the algorithm's registered ``network``
    preset (widths, head, generated layer, init scales; :class:`AlgorithmEntry`) with ``overrides`` applied.

    Args:
      algorithm: a registered algorithm (``"qmix"``, ``"mappo"`` — the actor —, ``"dagger"``).
      architecture: a :class:`~cashmarl.networks.agents.Architecture` or its value.
      task: a registered task (only the 12-robot widths depend on it).
      num_agents: ``>= 12`` selects the paper's large-team widths (Table "scale-hyperparams"; QMIX and MAPPO).
      faithful: also reproduce the reference code's network quirks (``Architecture.reference_quirks``): parameter
        counts of a faithful configuration equal the reference's. Default: our fixes (docs/deviations.md).
      **overrides: fields of ``AgentNetworkConfig`` to change, e.g. ``layer_norm=False``.
    """
    from cashmarl.networks.agents import AgentNetworkConfig, Architecture
    from cashmarl.tasks.registry import task_entry

    entry = algorithm_entry(algorithm)
    architecture = architecture_of(architecture)
    fields = dict(entry.network(task_entry(task).name, architecture.value, num_agents))
    if faithful:
        fields.update(architecture.reference_quirks())
    fields.update(overrides)
    return AgentNetworkConfig(architecture=architecture, **fields)


def architecture_of(value):
    """The :class:`~cashmarl.networks.agents.Architecture` named ``value``; one-line ValueError otherwise."""
    from cashmarl.networks.agents import Architecture

    try:
        return Architecture(value)
    except ValueError:
        allowed = ", ".join(a.value for a in Architecture)
        raise ValueError(f"unknown architecture {value!r}; choose one of {allowed}") from None


def paper_network_widths(algo: str, task: str, architecture: str, num_agents: int | None = None) -> dict:
    """``{"hidden_dim", "hyper_hidden_dim"}`` of the paper for a setting (for presets)."""
    ref = reference_config(algo, architecture, task=task, num_agents=num_agents)
    return {"hidden_dim": ref.hidden_dim, "hyper_hidden_dim": ref.hyper_hidden_dim}


def paper_team_section(architecture: str) -> dict:
    """The preset's ``task`` section for an architecture: one fixed team per seed where the paper trains so
    (``Architecture.trains_on_fixed_team``: INDV and RNN-ID), else nothing."""
    if architecture_of(architecture).trains_on_fixed_team:
        return {"task": {"team_sampling": "fixed-per-seed"}}
    return {}


# The `cpu` presets' training teams per task, where they differ from the paper's table (docs/learning.md, rows
# F3 and DF2): on Firefighting only the pool's teams that can cover both fires (split "train-feasible"); on the
# whole pool half the teams cannot, and MAPPO's seeds all stop at one fire of two.
CPU_TRAIN_TEAMS = {"firefighting": "train-feasible"}


def cpu_team_section(task: str, architecture: str) -> dict:
    """The ``cpu`` presets' ``task`` section: :func:`paper_team_section` plus :data:`CPU_TRAIN_TEAMS`."""
    section = dict(paper_team_section(architecture).get("task", {}))
    if task in CPU_TRAIN_TEAMS:
        section["train_teams"] = CPU_TRAIN_TEAMS[task]
    return {"task": section} if section else {}


@dataclass(frozen=True)
class RunConfig:
    """Seeds, budget, evaluation, checkpoints and logging: everything about *running*, nothing about learning."""

    total_timesteps: int = 5_000_000
    """Training budget in environment transitions (env steps summed over the parallel envs; reference 5e6)."""
    seed: int = 0
    """Base seed; seed i of the run uses PRNGKey(seed) folded with i, so seed i is the same in any group layout."""
    num_seeds: int = 1
    """Independent training seeds (the paper uses 10 for QMIX/MAPPO, 3 for DAgger)."""
    seeds_per_program: int = 0
    """How many seeds share one compiled program (vmapped together); 0 = all. On a few CPU cores vmapping seeds
    buys little; on a GPU use all."""
    shard_seeds: bool = True
    """Shard each program's seed axis over all local devices (jax.sharding) when it divides evenly."""
    chunk_updates: int = 0
    """Updates per compiled chunk between host visits (progress, logs, eval, checkpoints); 0 = one eval interval."""
    eval_interval: int = 50_000
    """Greedy evaluation on train (ID) and test (OOD) teams every this many env transitions (reference 50k); 0 =
    only at the start and the end."""
    eval_episodes: int = 32
    """Greedy episodes per evaluation, per team set and seed (reference 32)."""
    eval_snd: bool = False
    """Also log SND (behavioural diversity, docs/evaluation.md) of every periodic evaluation's episodes, per team
    set (``eval_id/snd``, ``eval_ood/snd``, ...), for SND learning curves (the paper's Figure ps-ablation). Costs one
    extra network pass per robot over the evaluation episodes; False = success and returns only (the default)."""
    stop_metric: str = ""
    """Stop early at the first evaluation where the mean over seeds of this evaluation metric (e.g.
    'eval_ood/success') reaches ``stop_at``; '' = always train the whole budget. The learning-rate and exploration
    schedules still follow ``total_timesteps``; time-to-quality benchmarks use this."""
    stop_at: float = 1.0
    """Threshold of ``stop_metric`` (reached when mean >= stop_at)."""
    select_metric: str = ""
    """Keep, per seed, the policy of the evaluation where this evaluation metric was highest (ties: the later one),
    and report that evaluation as the run's final one; a comma-separated list scores by the mean of its metrics
    (e.g. 'eval_id/success,eval_val/success'). '' = the policy after the last update. Select on training or
    validation teams (``task.validation_teams``), never on the test teams you report."""
    time_limit_s: float = 0.0
    """Stop (with a final evaluation and checkpoint) at the first chunk end after this many seconds of training
    wall-clock (compile included) of this call (a resumed run gets the limit afresh); 0 = no limit. The schedules
    still follow ``total_timesteps``. A time limit makes where a run stops depend on the machine's speed, so the same
    seed may give other numbers elsewhere."""
    checkpoint_interval: int = 500_000
    """Checkpoint every this many env transitions (rounded to chunk ends), and always at the end; 0 = end only."""
    keep_checkpoints: int = 2
    """How many of the newest checkpoints to keep."""
    progress: bool = True
    """Show a progress bar on stderr: env steps per seed, env-steps/s of all seeds together, ETA, latest eval
    success (mean over seeds)."""
    tensorboard: bool = True
    """Write TensorBoard event files to <run_dir>/tensorboard."""
    wandb: bool = False
    """Also log to Weights & Biases (needs the optional 'wandb' package); off by default."""
    wandb_project: str = "cashmarl"
    """W&B project name when wandb is on."""


@dataclass(frozen=True)
class TrainConfig:
    """A complete, resolved training configuration."""

    algo: str = "qmix"
    """Registered algorithm name (qmix, mappo, dagger)."""
    task: TaskConfig = field(default_factory=TaskConfig)
    """Task section."""
    network: NetworkConfig = field(default_factory=NetworkConfig)
    """Agent-network section."""
    algorithm: Any = None
    """The algorithm's own section (its registered dataclass)."""
    run: RunConfig = field(default_factory=RunConfig)
    """Run section."""


# ----------------------------------------------------------------------------------------------------------------
# Algorithm registry


@dataclass(frozen=True)
class AlgorithmEntry:
    """What an algorithm registers so the config, CLI and engine can use it without importing it statically.

    Attributes:
      name: CLI name (``--algo``).
      config_cls: frozen dataclass of the ``algorithm`` section.
      build: ``build(config: TrainConfig) -> Algorithm`` (see :mod:`cashmarl.training.engine`).
      preset: ``preset(task: str, architecture: str) -> nested dict`` of paper overrides for all sections.
      presets: further named presets (``--preset NAME``), e.g. DAgger's ``"cpu"``; ``"paper"`` is always ``preset``.
      check: ``check(config: TrainConfig) -> None``; raises ValueError for combinations this algorithm cannot run.
      architectures: architectures this algorithm supports; None = every ``Architecture``.
      network: ``network(task, architecture, num_agents) -> dict`` of ``AgentNetworkConfig`` fields: the paper's
        agent network for this algorithm (widths, head, generated layer, init scales); see :func:`reference_config`.
    """

    name: str
    config_cls: type
    build: Callable[[TrainConfig], Any]
    preset: Callable[[str, str], dict] = lambda task, arch: {}
    presets: Mapping[str, Callable[[str, str], dict]] = field(default_factory=dict)
    check: Callable[[TrainConfig], None] = lambda config: None
    architectures: tuple[str, ...] | None = None
    network: Callable[[str, str, int | None], dict] = lambda task, architecture, num_agents: {}


_REGISTRY: dict[str, AlgorithmEntry] = {}
# Built-in algorithms, imported lazily by name (keeps the training layer free of imports from the algorithms layer).
_BUILTIN_MODULES = {
    "qmix": "cashmarl.algorithms.qmix",
    "mappo": "cashmarl.algorithms.mappo",
    "dagger": "cashmarl.algorithms.dagger",
}


def register_algorithm(entry: AlgorithmEntry) -> AlgorithmEntry:
    """Registers (or re-registers) an algorithm; called at import time by each algorithm module."""
    _REGISTRY[entry.name] = entry
    return entry


def available_algorithms() -> tuple[str, ...]:
    """Names of the algorithms that can be imported here."""
    names = set(_REGISTRY)
    for name, module in _BUILTIN_MODULES.items():
        if importlib.util.find_spec(module) is not None:
            names.add(name)
    return tuple(sorted(names))


def algorithm_entry(name: str) -> AlgorithmEntry:
    """Looks up an algorithm, importing the built-in module on first use."""
    if name not in _REGISTRY and name in _BUILTIN_MODULES:
        try:
            importlib.import_module(_BUILTIN_MODULES[name])
        except ModuleNotFoundError as error:
            if error.name != _BUILTIN_MODULES[name]:
                raise
    if name not in _REGISTRY:
        raise ValueError(f"unknown algorithm {name!r}; available: {', '.join(available_algorithms()) or 'none'}")
    return _REGISTRY[name]


# ----------------------------------------------------------------------------------------------------------------
# Field docs, dict conversion, type checking


def field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of a dataclass (empty string where there is none)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, after in zip(body, body[1:] + [None]):
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                doc = ""
                if (
                    isinstance(after, ast.Expr)
                    and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)
                ):
                    doc = " ".join(after.value.value.split())
                docs[node.target.id] = doc
    return docs


def _hints(cls: type) -> dict[str, Any]:
    module = importlib.import_module(cls.__module__)
    return typing.get_type_hints(cls, globalns=vars(module))


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return " | ".join(repr(a) for a in typing.get_args(tp))
    if origin in (typing.Union, types.UnionType):
        return " | ".join(_type_name(a) for a in typing.get_args(tp))
    if tp is type(None):
        return "None"
    if origin is tuple:
        args = typing.get_args(tp)
        return f"tuple[{', '.join(_type_name(a) for a in args)}]"
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, key: str) -> Any:
    """Checks ``value`` against the annotation ``tp``; returns it (ints accepted for floats). Raises ValueError."""
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if origin is Literal:
        if value in typing.get_args(tp):
            return value
        raise ValueError(f"{key}: {value!r} is not allowed; choose one of {_type_name(tp)}")
    if origin in (typing.Union, types.UnionType):
        for option in typing.get_args(tp):
            try:
                return _coerce(value, option, key)
            except ValueError:
                continue
        raise ValueError(f"{key}: expected {_type_name(tp)}, got {value!r}")
    if tp is type(None):
        if value is None:
            return None
        raise ValueError(f"{key}: expected None, got {value!r}")
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{key}: expected {_type_name(tp)}, got {value!r}")
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], key) for v in value)
        if len(args) != len(value):
            raise ValueError(f"{key}: expected {_type_name(tp)}, got {value!r}")
        return tuple(_coerce(v, a, key) for v, a in zip(value, args))
    if tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
            return int(value)  # lets users write 5e6 for an integer budget
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif tp is str:
        if isinstance(value, str):
            return value
    elif is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if isinstance(value, Mapping):
            return _from_dict(tp, value, key)
    else:
        return value
    raise ValueError(f"{key}: expected {_type_name(tp)}, got {value!r}")


def _from_dict(cls: type, data: Mapping[str, Any], prefix: str, base: Any = None) -> Any:
    """Builds (or updates ``base`` of) dataclass ``cls`` from a nested mapping, rejecting unknown keys."""
    hints = _hints(cls)
    names = [f.name for f in fields(cls)]
    unknown = [k for k in data if k not in names]
    if unknown:
        where = f"{prefix}." if prefix else ""
        raise ValueError(f"unknown config key {where}{unknown[0]!r}; {cls.__name__} has: {', '.join(names)}")
    base = cls() if base is None else base
    updates = {}
    for name, value in data.items():
        key = f"{prefix}.{name}" if prefix else name
        current = getattr(base, name)
        if is_dataclass(hints[name]) and isinstance(value, Mapping):
            updates[name] = _from_dict(hints[name], value, key, base=current)
        else:
            updates[name] = _coerce(value, hints[name], key)
    return replace(base, **updates)


def to_dict(config: Any) -> dict:
    """A config (or section) as plain nested dicts/lists/scalars, ready for YAML."""
    out = {}
    for f in fields(config):
        value = getattr(config, f.name)
        if is_dataclass(value):
            value = to_dict(value)
        elif isinstance(value, tuple):
            value = list(value)
        out[f.name] = value
    return out


def deep_merge(base: dict, update: Mapping) -> dict:
    """``base`` with ``update`` merged in, recursively for nested mappings (neither argument is modified)."""
    merged = dict(base)
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(data, Mapping):
        out = {}
        for key, value in data.items():
            out.update(_flatten(value, f"{prefix}{key}."))
        return out
    return {prefix[:-1]: data}


LOGGING_FIELDS = ("run.eval_snd", "run.progress", "run.tensorboard", "run.wandb", "run.wandb_project")
"""Config fields that change only what a run logs, never what it trains or its final evaluation: two configs that
differ only here describe the same result (:func:`result_differences`)."""


PERSISTENCE_FIELDS = ("run.checkpoint_interval", "run.keep_checkpoints")
"""Config fields that change only when a run writes checkpoints and how many it keeps: checkpoints fall on chunk
ends and chunks do not depend on them, so two runs that differ only here train and evaluate identically."""

NON_RESULT_FIELDS = LOGGING_FIELDS + PERSISTENCE_FIELDS
"""The fields a run may change when it resumes (``cashmarl train --resume RUN --set run.checkpoint_interval=...``):
they never change what it trains or its final evaluation."""


def result_differences(had: Mapping, wants: Mapping) -> list[tuple[str, Any, Any]]:
    """:func:`config_differences` without :data:`NON_RESULT_FIELDS`: empty when both configs produce the same
    run."""
    return [entry for entry in config_differences(had, wants) if entry[0] not in NON_RESULT_FIELDS]


def non_result_settings(config: "TrainConfig") -> dict:
    """``config``'s values of :data:`NON_RESULT_FIELDS` as a nested overrides dict (:func:`apply_overrides` form),
    e.g. ``{"run": {"checkpoint_interval": 100000, ...}}``."""
    flat = _flatten(to_dict(config))
    out: dict = {}
    for dotted in NON_RESULT_FIELDS:
        _set_dotted(out, dotted.split("."), flat[dotted], dotted)
    return out


def _set_dotted(nested: dict, parts: list[str], value: Any, what: str) -> None:
    """``nested[parts[0]][parts[1]]... = value``, creating the sections on the way; a one-line ValueError naming
    ``what`` when a part is already a value (``run=1`` then ``run.num_seeds=3``)."""
    node = nested
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ValueError(f"override {what!r} conflicts with an earlier override")
    node[parts[-1]] = value


def config_differences(had: Mapping, wants: Mapping) -> list[tuple[str, Any, Any]]:
    """``[(dotted key, value in had, value in wants)]``, sorted by key, for every field where two nested config
    dicts (:func:`to_dict` form) differ; a field missing on one side reads as None there."""
    had, wants = _flatten(had), _flatten(wants)
    return [(key, had.get(key), wants.get(key)) for key in sorted(set(had) | set(wants))
            if had.get(key) != wants.get(key)]


def parse_overrides(pairs: list[str] | tuple[str, ...]) -> dict:
    """``["algorithm.lr=0.001", "run.num_seeds=3"]`` → nested dict; values are parsed as YAML scalars."""
    nested: dict = {}
    for pair in pairs:
        if "=" not in pair:
            raise ValueError(f"override {pair!r} is not of the form section.key=value")
        key, raw = pair.split("=", 1)
        parts = key.strip().split(".")
        if not all(parts):
            raise ValueError(f"override {pair!r} has an empty key part")
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            value = raw
        if isinstance(value, str) and any(c.isdigit() for c in value):
            try:  # YAML 1.1 reads "5e6" as a string; users mean a number
                value = int(value) if value.strip().lstrip("+-").isdigit() else float(value)
            except ValueError:
                pass
        _set_dotted(nested, parts, value, pair)
    return nested


# ----------------------------------------------------------------------------------------------------------------
# Building and validating


def default_config(algo: str) -> TrainConfig:
    """Library defaults for ``algo`` (before any preset)."""
    entry = algorithm_entry(algo)
    return TrainConfig(algo=algo, algorithm=entry.config_cls())


def build_config(
    algo: str = "qmix",
    task: str = "firefighting",
    architecture: str = "cash",
    overrides: Mapping[str, Any] | None = None,
    preset: bool = True,
    preset_name: str = "paper",
) -> TrainConfig:
    """Defaults → preset ``preset_name`` for ``algo × task × architecture`` → ``overrides`` (nested dict), validated.

    Raises:
      ValueError: one line naming the bad key/value and what is allowed.
    """
    from cashmarl.tasks.registry import task_entry

    task_entry(task)  # one-line ValueError naming the registered tasks
    architecture_of(architecture)
    entry = algorithm_entry(algo)
    data: dict = {"task": {"name": task}, "network": {"architecture": architecture}}
    if preset:
        named_presets = {"paper": entry.preset, **entry.presets}
        if preset_name not in named_presets:
            raise ValueError(f"unknown preset {preset_name!r} for {algo}; choose one of {', '.join(named_presets)}")
        data = deep_merge(data, named_presets[preset_name](task, architecture))
    if overrides:
        data = deep_merge(data, overrides)
    return from_dict({**data, "algo": algo})


def from_dict(data: Mapping[str, Any]) -> TrainConfig:
    """A validated :class:`TrainConfig` from a nested mapping (e.g. a run folder's config.yaml)."""
    if not isinstance(data, Mapping):
        raise ValueError(f"a config must be a mapping of sections, got {type(data).__name__}")
    algo = data.get("algo", "qmix")
    if not isinstance(algo, str):
        raise ValueError(f"algo: expected a string, got {algo!r}")
    entry = algorithm_entry(algo)
    rest = {k: v for k, v in data.items() if k not in ("algo", "algorithm")}
    config = _from_dict(TrainConfig, rest, "", base=TrainConfig(algo=algo, algorithm=entry.config_cls()))
    algorithm_section = data.get("algorithm") or {}
    if not isinstance(algorithm_section, Mapping):
        raise ValueError(f"algorithm: expected a mapping, got {algorithm_section!r}")
    config = replace(config, algorithm=_from_dict(entry.config_cls, algorithm_section, "algorithm"))
    validate(config)
    return config


def apply_overrides(config: TrainConfig, overrides: Mapping[str, Any]) -> TrainConfig:
    """``config`` with nested ``overrides`` applied and re-validated."""
    return from_dict(deep_merge(to_dict(config) | {"algo": config.algo}, overrides))


def _check_positive(config: Any, prefix: str, names: tuple[str, ...], allow_zero: tuple[str, ...] = ()) -> None:
    for name in names:
        value = getattr(config, name)
        if value is not None and (value < 0 or (value == 0 and name not in allow_zero)):
            bound = ">= 0" if name in allow_zero else "> 0"
            raise ValueError(f"{prefix}.{name} must be {bound}, got {value}")


def check_finite(section: Any, prefix: str = "") -> None:
    """Rejects NaN and ±inf in every float of a config (or section), nested sections and tuples included: walks
    ``dataclasses.fields``, so a field added to any section is covered without being listed here."""
    for f in fields(section):
        value = getattr(section, f.name)
        key = f"{prefix}.{f.name}" if prefix else f.name
        if is_dataclass(value):
            check_finite(value, key)
            continue
        for item in value if isinstance(value, tuple) else (value,):
            if isinstance(item, float) and not math.isfinite(item):
                raise ValueError(f"{key}={item!r} is not allowed; it must be a finite number")


def validate(config: TrainConfig) -> None:
    """Rejects impossible settings with a one-line ValueError (called by every constructor in this module)."""
    from cashmarl.tasks.registry import task_entry

    check_finite(config)
    entry = algorithm_entry(config.algo)
    task_entry(config.task.name)
    arch = config.network.architecture
    architecture = architecture_of(arch)
    if entry.architectures is not None and arch not in entry.architectures:
        raise ValueError(
            f"network.architecture {arch!r} is not supported by {config.algo}; choose one of "
            f"{', '.join(entry.architectures)}"
        )
    _check_positive(config.task, "task", ("num_agents", "neighbours"))
    _check_positive(config.network, "network", ("hidden_dim", "hyper_hidden_dim"))
    _check_positive(
        config.run,
        "run",
        ("total_timesteps", "num_seeds", "seeds_per_program", "chunk_updates", "eval_interval", "eval_episodes",
         "checkpoint_interval", "keep_checkpoints", "time_limit_s"),
        allow_zero=("seeds_per_program", "chunk_updates", "eval_interval", "checkpoint_interval", "time_limit_s"),
    )
    if config.task.neighbours is not None and config.task.num_agents is not None:
        if config.task.neighbours >= config.task.num_agents:
            raise ValueError(
                f"task.neighbours={config.task.neighbours} must be smaller than task.num_agents="
                f"{config.task.num_agents}"
            )
    if architecture.needs_full_observation and config.task.neighbours is not None:
        raise ValueError(f"network.architecture={arch!r} needs the full observation; unset task.neighbours")
    if architecture.needs_fixed_team and config.task.team_sampling != "fixed-per-seed":
        # INDV trains one network per robot slot; a team that changes between episodes would hand a slot's network a
        # different robot (paper: "we trained each seed on a single unique multi-robot team").
        raise ValueError(
            f"network.architecture={arch!r} needs task.team_sampling='fixed-per-seed' (one network per robot cannot "
            "follow a changing team)"
        )
    prefixes = ("eval_id/", "eval_ood/", "eval_val/") if config.task.validation_teams else ("eval_id/", "eval_ood/")
    allowed = " or ".join(f"'{p}...'" for p in prefixes)
    if config.run.stop_metric and not (config.run.stop_metric.startswith(prefixes)
                                       and config.run.eval_interval > 0):
        raise ValueError(
            f"run.stop_metric={config.run.stop_metric!r} must name an evaluation metric ({allowed}, e.g. "
            "'eval_ood/success') and needs run.eval_interval > 0"
        )
    for name in select_metrics(config.run):
        if not name.startswith(prefixes):
            raise ValueError(f"run.select_metric={config.run.select_metric!r}: {name!r} is not an evaluation metric "
                             f"({allowed}; 'eval_val/...' needs task.validation_teams)")
    if config.run.seeds_per_program > config.run.num_seeds:
        raise ValueError(
            f"run.seeds_per_program={config.run.seeds_per_program} exceeds run.num_seeds={config.run.num_seeds}"
        )
    entry.check(config)


def select_metrics(run_config: RunConfig) -> list[str]:
    """The metric names of ``run.select_metric`` (empty: no selection, the last policy is the run's)."""
    return [name.strip() for name in run_config.select_metric.split(",") if name.strip()]


# ----------------------------------------------------------------------------------------------------------------
# YAML and help


def dump_yaml(config: TrainConfig) -> str:
    """The resolved config as YAML (the run folder's ``config.yaml``)."""
    data = {"algo": config.algo, **{k: v for k, v in to_dict(config).items() if k != "algo"}}
    return yaml.safe_dump(data, sort_keys=False)


def load_yaml(text_or_path: str) -> TrainConfig:
    """Parses and validates a config YAML (text or a path to a ``.yaml``/``.yml`` file)."""
    if "\n" not in text_or_path and text_or_path.endswith((".yaml", ".yml")):
        return load_yaml_file(text_or_path)
    return _config_from_yaml_text(text_or_path)


def _config_from_yaml_text(text: str) -> TrainConfig:
    try:
        data = cashmarl_io.load_yaml(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ValueError(f"config YAML does not parse: {problem}{at}") from None
    return from_dict(data or {})


def load_yaml_file(path, what: str = "config file") -> TrainConfig:
    """Reads, parses and validates a config YAML file; every problem is one line naming ``what`` and the file."""
    text = cashmarl_io.read_text(path, what=what)
    try:
        return _config_from_yaml_text(text)
    except ValueError as error:
        raise ValueError(f"{what} {str(path)!r}: {error}") from None


def describe_fields(config: TrainConfig | None = None, algo: str = "qmix") -> str:
    """Help text: every ``section.key`` with its type, default (or value in ``config``) and docstring."""
    config = config or default_config(algo)
    lines = []
    for section in ("task", "network", "algorithm", "run"):
        value = getattr(config, section)
        cls = type(value)
        lines.append(f"{section} ({cls.__name__}):")
        docs, hints = field_docs(cls), _hints(cls)
        for f in fields(cls):
            lines.append(f"  {section}.{f.name} [{_type_name(hints[f.name])}] = {getattr(value, f.name)!r}")
            if docs.get(f.name):
                lines.append(textwrap.fill(docs[f.name], 116, initial_indent="      ", subsequent_indent="      "))
    return "\n".join(lines)


def run_name(config: TrainConfig) -> str:
    """A default run-folder name, e.g. ``qmix-firefighting-cash-s0``."""
    return f"{config.algo}-{config.task.name}-{config.network.architecture}-s{config.run.seed}"


__all__ = [
    "AlgorithmEntry",
    "LOGGING_FIELDS",
    "NON_RESULT_FIELDS",
    "PERSISTENCE_FIELDS",
    "NetworkConfig",
    "RunConfig",
    "TaskConfig",
    "TrainConfig",
    "algorithm_entry",
    "apply_overrides",
    "agent_network_config",
    "available_algorithms",
    "architecture_of",
    "paper_network_widths",
    "paper_team_section",
    "reference_config",
    "build_config",
    "check_finite",
    "config_differences",
    "default_config",
    "describe_fields",
    "dump_yaml",
    "field_docs",
    "from_dict",
    "load_yaml",
    "load_yaml_file",
    "parse_overrides",
    "register_algorithm",
    "non_result_settings",
    "result_differences",
    "run_name",
    "to_dict",
    "validate",
]
