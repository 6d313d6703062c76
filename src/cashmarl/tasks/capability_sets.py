"""Per-robot capability *sets*: each robot belongs to a class, and each of its capabilities is drawn uniformly
and independently from that class's list of values at every reset.

This is the Robotarium tasks' team distribution (CASH-MARBLER draws, per robot and per capability, from the
paper's "capability sets" tables; e.g. Material Transport's two fast robots take their speed from
{0.40, ..., 0.60} and their capacity from {4, ..., 12}). It complements :class:`cashmarl.tasks.teams.TeamSet`
(pools and explicit teams) and quacks like one where the tasks and the evaluator need it: ``task``,
``capability_names``, ``team_size``, ``sample(key)``, ``pool`` / ``teams`` (both None: every evaluation episode
draws a fresh team), ``split``, ``description``, ``source``.

File format (YAML or JSON), next to the team files in ``cashmarl/tasks/data/``::

    task: material_transport
    split: train
    capabilities: [speed, capacity]
    classes:                       # class -> capability -> the values drawn from (uniformly)
      fast: {speed: [0.40, 0.45, 0.50, 0.55, 0.60], capacity: [4, 6, 8, 10, 12]}
      slow: {speed: [0.10, 0.15, 0.20, 0.25, 0.30], capacity: [14, 16, 18, 20, 22]}
    robots: [fast, fast, slow, slow]   # robot i's class; team_size = len(robots)

References:
  Fu et al., CoRL 2025, Appendix "Capability Sampling Details" (Material Transport and Predator Capture Prey
  capability sets). docs/robotarium.md lists the shipped sets.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import yaml

_FILE_KEYS = ("task", "split", "description", "capabilities", "classes", "robots")


def _fail(where: str, message: str) -> ValueError:
    return ValueError(" ".join(f"{where}: {message}".split()))


@dataclasses.dataclass(frozen=True, eq=False)
class CapabilitySets:
    """A validated per-robot-class distribution of teams.

    Attributes:
      task: the task name.
      capability_names: the task's capability fields, in its order.
      classes: ``{class: ((values of capability 0), (values of capability 1), ...)}``.
      robot_classes: robot i's class, ``len = team_size``.
      split, description, source: as in :class:`~cashmarl.tasks.teams.TeamSet`.
    """

    task: str
    capability_names: tuple[str, ...]
    classes: Mapping[str, tuple[tuple[float, ...], ...]]
    robot_classes: tuple[str, ...]
    split: str | None = None
    description: str = ""
    source: str = "CapabilitySets"

    pool = None  # never a pool or a table: the evaluator samples every episode's team
    teams = None
    num_teams = None
    is_pool = False

    def __post_init__(self):
        where = self.source
        if len(self.robot_classes) < 1:
            raise _fail(where, "robots is empty; give at least one robot class")
        for i, name in enumerate(self.robot_classes):
            if name not in self.classes:
                raise _fail(where, f"robot {i} has unknown class {name!r}; allowed: {', '.join(self.classes)}")
        for name, values in self.classes.items():
            if len(values) != len(self.capability_names):
                raise _fail(where, f"class {name!r} has {len(values)} capability lists; expected "
                            f"{len(self.capability_names)} ({', '.join(self.capability_names)})")
            for capability, options in zip(self.capability_names, values):
                if len(options) == 0:
                    raise _fail(where, f"class {name!r} {capability} has no values; give at least one")
                for value in options:
                    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                            or value < 0:
                        raise _fail(where, f"class {name!r} {capability} value {value!r} is not allowed; "
                                    "capabilities must be finite numbers >= 0")

    @property
    def team_size(self) -> int:
        return len(self.robot_classes)

    @property
    def num_capabilities(self) -> int:
        return len(self.capability_names)

    def _tables(self):
        width = max(len(v) for values in self.classes.values() for v in values)
        table = np.zeros((self.team_size, self.num_capabilities, width), np.float32)
        counts = np.zeros((self.team_size, self.num_capabilities), np.int32)
        for i, name in enumerate(self.robot_classes):
            for c, options in enumerate(self.classes[name]):
                table[i, c, : len(options)] = options
                counts[i, c] = len(options)
        return table, counts

    def sample(self, key) -> jnp.ndarray:
        """One team ``[N, m]`` float32: every robot's every capability drawn uniformly from its class's values."""
        table, counts = self._tables()
        index = jnp.floor(jax.random.uniform(key, counts.shape) * counts).astype(jnp.int32)
        index = jnp.minimum(index, counts - 1)
        return jnp.take_along_axis(jnp.asarray(table), index[..., None], axis=-1)[..., 0]

    def value_sets(self) -> np.ndarray:
        """``[N, m]`` object array of each robot's allowed values (for tests and docs)."""
        out = np.empty((self.team_size, self.num_capabilities), object)
        for i, name in enumerate(self.robot_classes):
            for c, options in enumerate(self.classes[name]):
                out[i, c] = tuple(options)
        return out

    def enumerate(self):
        raise _fail(self.source, "enumerate() needs explicit teams; capability sets are sampled (use sample())")


def capability_sets_from_mapping(data, *, task: str, capability_names: tuple[str, ...],
                                 source: str = "capability sets") -> CapabilitySets:
    """Validate a parsed capability-sets file (see the module docstring) for ``task``."""
    where = source
    if not isinstance(data, Mapping):
        raise _fail(where, f"expected a mapping with fields {', '.join(_FILE_KEYS)}, got {type(data).__name__}")
    unknown = [k for k in data if k not in _FILE_KEYS]
    if unknown:
        raise _fail(where, f"unknown field {unknown[0]!r}; allowed: {', '.join(_FILE_KEYS)}")
    if data.get("task", task) != task:
        raise _fail(where, f"file is for task {data.get('task')!r}, not {task!r}")
    declared = data.get("capabilities")
    if declared is not None and tuple(declared) != tuple(capability_names):
        raise _fail(where, f"capabilities {declared!r} must be {list(capability_names)!r} (the task's order)")
    classes = data.get("classes")
    if not isinstance(classes, Mapping) or not classes:
        raise _fail(where, "field 'classes' must map class names to {capability: [values]}")
    parsed = {}
    for name, fields in classes.items():
        if not isinstance(fields, Mapping):
            raise _fail(where, f"class {name!r} must map capability names to value lists, got {fields!r}")
        bad = [k for k in fields if k not in capability_names]
        if bad:
            raise _fail(where, f"class {name!r} has unknown capability {bad[0]!r}; allowed: {', '.join(capability_names)}")
        missing = [k for k in capability_names if k not in fields]
        if missing:
            raise _fail(where, f"class {name!r} is missing capability {missing[0]!r}")
        lists = []
        for capability in capability_names:
            values = fields[capability]
            if isinstance(values, (int, float)) and not isinstance(values, bool):
                values = [values]
            if not isinstance(values, Sequence) or isinstance(values, str):
                raise _fail(where, f"class {name!r} {capability} must be a list of numbers, got {values!r}")
            lists.append(tuple(values))
        parsed[str(name)] = tuple(lists)
    robots = data.get("robots")
    if not isinstance(robots, Sequence) or isinstance(robots, str):
        raise _fail(where, f"field 'robots' must list each robot's class, got {robots!r}")
    return CapabilitySets(task, tuple(capability_names), parsed, tuple(str(r) for r in robots),
                          split=data.get("split"), description=str(data.get("description", "")), source=source)


def read_team_file(path) -> dict:
    """Parse a ``.yaml``/``.yml``/``.json`` file into a mapping (one-line errors for missing/unparsable files)."""
    path = Path(path)
    if path.suffix.lower() not in (".yaml", ".yml", ".json"):
        raise ValueError(f"team file {str(path)!r}: extension {path.suffix!r} not allowed; allowed: .yaml, .yml, .json")
    if not path.is_file():
        raise ValueError(f"team file {str(path)!r} not found")
    text = path.read_text()
    try:
        return json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as error:
        raise ValueError(f"team file {str(path)!r}: cannot parse: {' '.join(str(error).split())}") from None
