"""The task registry: one :class:`TaskEntry` per task carries everything the rest of cashmarl asks about a task.

``cashmarl.make(name)`` builds a registered task; ``cashmarl.expert_policy(name)`` gives its expert. A new task is
one module (a :class:`~cashmarl.tasks.base.CapabilityEnv` subclass) plus one call::

    cashmarl.register_task("my_task", MyTask, teams={3: {"train": "my_task_train.yaml", "test": "my_task_test.yaml"}},
                           expert=my_expert_factory, label="My task")

after which training (every algorithm), ``cashmarl eval``, ``cashmarl render``, team files, parameter counts and
experiment tables accept ``"my_task"``. The entry is the only place that knows a task's class, capability names
(read from the class), built-in team tables and sizes, expert, display label and render drawing; see
docs/architecture.md ("Task registry").

Tasks outside the package can also register from an installed distribution through the ``cashmarl.tasks`` entry-point
group (each entry point names a module, imported on the first registry lookup, that calls :func:`register_task`).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.resources
import inspect
from collections.abc import Mapping
from typing import Any, Callable

from cashmarl.tasks.base import CapabilityEnv
from cashmarl.tasks.firefighting import Firefighting
from cashmarl.tasks.mining import Mining
from cashmarl.tasks.robotarium.material_transport import MaterialTransport
from cashmarl.tasks.robotarium.predator_capture_prey import PredatorCapturePrey

__all__ = ["TaskEntry", "TaskTable", "register_task", "task_entry", "task_names", "packaged_team_tables", "make",
           "expert_policy"]

TEAM_SPLITS = ("train", "test")
"""Team tables every registered task provides for each of its built-in team sizes."""

# Modules of the package that register tasks when imported (a task module ending with one register_task call).
BUILTIN_TASK_MODULES: tuple[str, ...] = ()
ENTRY_POINT_GROUP = "cashmarl.tasks"


@dataclasses.dataclass(frozen=True)
class TaskEntry:
    """Everything cashmarl needs to know about one task.

    Attributes:
      name: the registered name (lower case), as for ``cashmarl.make`` and ``task.name`` of a training config.
      env_class: the :class:`~cashmarl.tasks.base.CapabilityEnv` subclass; ``make`` passes it ``teams=`` (a
        ``TeamSet``), ``num_agents=`` and the user's options.
      teams: built-in team tables, ``{team_size: {"train": source, "test": source}}``; a source is a team file path
        (or ``importlib.resources`` file), a mapping with a team file's fields, or a ``TeamSet``. The first size is the
        default team size unless ``default_num_agents`` says otherwise.
      expert: ``expert(**options) -> policy(key, state) -> {agent: action}`` (jit-able), or None (no expert: DAgger
        and ``--policy expert`` are then unavailable for the task).
      reference_expert_options: options of ``expert`` that reproduce the reference code's expert (DAgger's
        ``algorithm.reference_expert``), e.g. Firefighting ``{"assignment": "reference"}``.
      label: name in tables and plots (default: the name in title case).
      draw: ``draw(ax, env, record, t) -> legend`` draws frame ``t`` of an episode for ``cashmarl render`` (see
        :mod:`cashmarl.tasks.drawing`); None = robots only.
      aliases: other accepted spellings of the name.
      default_num_agents: team size when none is asked for; None = the first key of ``teams``.
    """

    name: str
    env_class: type
    teams: Mapping[int, Mapping[str, Any]]
    expert: Callable[..., Callable] | None = None
    reference_expert_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    label: str = ""
    draw: Callable | None = None
    aliases: tuple[str, ...] = ()
    default_num_agents: int | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or self.name != self.name.lower():
            raise ValueError(f"task name {self.name!r} must be a non-empty lower-case string")
        if not (isinstance(self.env_class, type) and issubclass(self.env_class, CapabilityEnv)):
            raise ValueError(f"task {self.name!r}: env_class must be a CapabilityEnv subclass, got {self.env_class!r}")
        if not self.env_class.capability_names:
            raise ValueError(f"task {self.name!r}: {self.env_class.__name__}.capability_names is empty")
        if not isinstance(self.teams, Mapping) or not self.teams:
            raise ValueError(f"task {self.name!r}: teams must map a team size to {{'train': ..., 'test': ...}}")
        for size, splits in self.teams.items():
            if isinstance(size, bool) or not isinstance(size, int) or size < 2:
                raise ValueError(f"task {self.name!r}: team size {size!r} must be an integer >= 2")
            missing = [s for s in TEAM_SPLITS if not isinstance(splits, Mapping) or s not in splits]
            if missing:
                raise ValueError(f"task {self.name!r}: teams[{size}] lacks {missing[0]!r}; give {', '.join(TEAM_SPLITS)}")
        object.__setattr__(self, "teams", {int(k): dict(v) for k, v in self.teams.items()})
        if self.default_num_agents is None:
            object.__setattr__(self, "default_num_agents", next(iter(self.teams)))
        elif self.default_num_agents not in self.teams:
            raise ValueError(f"task {self.name!r}: default_num_agents={self.default_num_agents} has no team tables; "
                             f"sizes: {', '.join(map(str, self.teams))}")
        if self.expert is not None and not callable(self.expert):
            raise ValueError(f"task {self.name!r}: expert must be a factory expert(**options) -> policy, or None")
        object.__setattr__(self, "label", self.label or self.name.replace("_", " ").title())
        object.__setattr__(self, "aliases", tuple(a.lower() for a in self.aliases))

    @property
    def capability_names(self) -> tuple[str, ...]:
        """The capability fields, in the task's order (the class's ``capability_names``)."""
        return tuple(self.env_class.capability_names)

    @property
    def team_sizes(self) -> tuple[int, ...]:
        """Team sizes with built-in team tables."""
        return tuple(self.teams)

    @property
    def max_steps(self) -> int:
        """Episode length of the task as trained: the class's ``max_steps`` default (Firefighting and Mining 50,
        Material Transport 70, Predator Capture Prey 80); a training config has no episode-length option, so presets
        (MAPPO's rollout, DAgger's steps per iteration) ask for it here."""
        for klass in self.env_class.__mro__:  # a subclass that does not take max_steps keeps its base's default
            parameter = inspect.signature(klass.__init__).parameters.get("max_steps")
            if parameter is not None and isinstance(parameter.default, int):
                return parameter.default
        raise ValueError(f"task {self.name!r}: {self.env_class.__name__}.__init__ has no integer max_steps default")

    @property
    def completion_metric(self) -> str | None:
        """The ``info`` metric that measures how much of the task got done (the paper's 12-robot "task completion":
        Material Transport ``material_delivered``, Predator Capture Prey ``prey_captured``); the class attribute
        ``completion_metric``, None where the task declares none."""
        return getattr(self.env_class, "completion_metric", None)

    def options(self) -> tuple[str, ...]:
        """Keyword options ``make`` accepts for this task (the class's constructor keywords but ``teams``)."""
        return tuple(p for p in inspect.signature(self.env_class.__init__).parameters if p not in ("self", "teams"))

    def make_expert(self, reference: bool = False, **options):
        """The expert policy; ``reference=True`` adds :attr:`reference_expert_options`."""
        if self.expert is None:
            raise ValueError(f"task {self.name!r} has no expert policy (register_task(..., expert=...))")
        merged = {**(self.reference_expert_options if reference else {}), **options}
        allowed = list(inspect.signature(self.expert).parameters)
        unknown = [k for k in merged if k not in allowed]
        if unknown:
            raise ValueError(f"unknown option {unknown[0]!r} for the {self.name} expert; allowed: "
                             f"{', '.join(allowed) or 'none'}")
        return self.expert(**merged)


_REGISTRY: dict[str, TaskEntry] = {}
_ALIASES: dict[str, str] = {}
_plugins_loaded = False


def register_task(name: str | TaskEntry, env_class: type | None = None, **fields) -> TaskEntry:
    """Registers a task (or replaces the entry of the same name); returns its :class:`TaskEntry`.

    ``register_task("my_task", MyTask, teams={3: {"train": ..., "test": ...}}, expert=..., label=..., draw=...)``
    or ``register_task(TaskEntry(...))``. Raises a one-line ValueError for an invalid entry or an alias that names
    another task.
    """
    entry = name if isinstance(name, TaskEntry) else TaskEntry(name=name, env_class=env_class, **fields)
    if getattr(entry.env_class, "name", None) != entry.name:
        raise ValueError(f"task {entry.name!r}: {entry.env_class.__name__}.name is {entry.env_class.name!r}; "
                         "set the class attribute name to the registered name")
    for alias in (entry.name, *entry.aliases):
        owner = _ALIASES.get(alias, entry.name)
        if owner != entry.name:
            raise ValueError(f"task name or alias {alias!r} is already registered for task {owner!r}")
    for alias, owner in list(_ALIASES.items()):
        if owner == entry.name:
            del _ALIASES[alias]
    _REGISTRY[entry.name] = entry
    for alias in (entry.name, *entry.aliases):
        _ALIASES[alias] = entry.name
    return entry


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for module in BUILTIN_TASK_MODULES:
        importlib.import_module(module)
    from importlib.metadata import entry_points

    for point in entry_points(group=ENTRY_POINT_GROUP):
        point.load()


def task_names() -> tuple[str, ...]:
    """Registered task names, in registration order."""
    _load_plugins()
    return tuple(_REGISTRY)


def task_entry(name: str) -> TaskEntry:
    """The entry of a registered task (by name or alias, any case); one-line ValueError otherwise."""
    _load_plugins()
    key = name.lower() if isinstance(name, str) else None
    if key not in _ALIASES:
        raise ValueError(f"unknown task {name!r}; allowed: {', '.join(_REGISTRY)}")
    return _REGISTRY[_ALIASES[key]]


class TaskTable(Mapping):
    """A read-only ``{task: value}`` view of one field of the registered tasks, e.g. ``TaskTable(lambda e: e.label)``
    (always current: a task registered later appears in it). Only canonical names are keys, not aliases."""

    def __init__(self, value: Callable[[TaskEntry], Any]):
        self._value = value

    def __getitem__(self, task):
        entry = _REGISTRY.get(task) if isinstance(task, str) else None
        if entry is None:
            _load_plugins()
            entry = _REGISTRY.get(task) if isinstance(task, str) else None
        if entry is None:
            raise KeyError(task)
        return self._value(entry)

    def __iter__(self):
        return iter(task_names())

    def __len__(self):
        return len(task_names())


def make(name: str, teams="train", **options):
    """Build a task environment.

    Args:
      name: a registered task, e.g. ``"firefighting"`` or ``"mining"``.
      teams: ``"train"`` / ``"test"`` (the task's built-in tables for the team size; also ``"train-reference"``,
        the reference code's training distribution, ``"train-feasible"``, the training teams that can succeed in
        every episode, and ``"validation"``), a path to a team file (``.yaml``/``.yml``/``.json``), a mapping
        with a team file's fields, or a :class:`~cashmarl.tasks.teams.TeamSet`.
      **options: ``num_agents`` (default: the task's default size, or the team set's), ``neighbours`` (k-NN
        observation; ``num_agents=12, neighbours=3`` is the paper's 12-robot variant) and any keyword of the task
        class (:class:`~cashmarl.tasks.firefighting.Firefighting`, :class:`~cashmarl.tasks.mining.Mining`).

    Example::

        env = cashmarl.make("mining", teams="test", num_agents=12, neighbours=3)
    """
    from cashmarl.tasks.teams import resolve_teams

    entry = task_entry(name)
    allowed = entry.options()
    unknown = [k for k in options if k not in allowed]
    if unknown:
        raise ValueError(f"unknown option {unknown[0]!r} for task {entry.name!r}; allowed: {', '.join(allowed)}")
    num_agents = options.pop("num_agents", None)
    team_set = resolve_teams(teams, entry.name, num_agents)
    return entry.env_class(teams=team_set, num_agents=team_set.team_size, **options)


def expert_policy(name: str, **options):
    """The hand-coded expert of a task: a jit-able ``policy(key, state) -> {agent: action}``.

    Options: Firefighting ``assignment="all"`` (every robot→fire assignment, default) or ``"reference"`` (the
    reference's set-partition enumeration), ``tie_break="arrival"`` (default) or ``"index"`` (the reference's); see
    :mod:`cashmarl.tasks.experts`.
    """
    return task_entry(name).make_expert(**options)


# ---------------------------------------------------------------------------------------------------------------
# The built-in tasks


OPTIONAL_TEAM_SPLITS = ("validation", "deployment")
"""Further team tables a task may ship for some sizes (:func:`packaged_team_tables` adds the files present)."""


def packaged_team_tables(task: str, sizes: tuple[int, ...], package: str = "cashmarl.tasks",
                         folder: str = "data") -> dict:
    """``{size: {"train": file, "test": file, ...}}`` of team files shipped inside a package, named
    ``<folder>/<task>_<size>_<split>.yaml`` (the layout of the built-in tables): the ``teams`` of a registration.
    A size's ``validation`` / ``deployment`` tables are included where their files exist."""
    data = importlib.resources.files(package).joinpath(folder)
    tables = {n: {split: data.joinpath(f"{task}_{n}_{split}.yaml") for split in TEAM_SPLITS} for n in sizes}
    for n, splits in tables.items():
        for split in OPTIONAL_TEAM_SPLITS:
            if data.joinpath(f"{task}_{n}_{split}.yaml").is_file():
                splits[split] = data.joinpath(f"{task}_{n}_{split}.yaml")
    return tables


def _register_builtin_tasks() -> None:
    from cashmarl.tasks import drawing, experts
    from cashmarl.tasks.robotarium import experts as robotarium_experts

    register_task(
        "firefighting", Firefighting, teams=packaged_team_tables("firefighting", (3, 12)),
        expert=experts.firefighting_expert,
        reference_expert_options={"assignment": "reference", "tie_break": "index"},
        label="Firefighting", draw=drawing.draw_firefighting, aliases=("fire", "simple_fire"),
    )
    register_task(
        "mining", Mining, teams=packaged_team_tables("mining", (4, 12)), expert=experts.mining_expert,
        reference_expert_options={"tie_break": "index"}, label="Mining",
        draw=drawing.draw_mining, aliases=("transport", "simple_transport", "hmt"),
    )
    # The Robotarium tasks: their tables are capability-set files, read by the classes' own resolve_teams.
    register_task(
        "material_transport", MaterialTransport, teams=packaged_team_tables("material_transport", (4, 12)),
        expert=robotarium_experts.material_transport_expert, label="Material Transport", draw=drawing.draw_own_frame,
    )
    register_task(
        "predator_capture_prey", PredatorCapturePrey, teams=packaged_team_tables("predator_capture_prey", (4, 12)),
        expert=robotarium_experts.predator_capture_prey_expert, label="Predator Capture Prey",
        draw=drawing.draw_own_frame,
    )


_register_builtin_tasks()

