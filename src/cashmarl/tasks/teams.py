"""Teams as data: the robot pools / teams a task trains and is tested on, loaded from validated files.

A team is ``N`` robots, each a vector of named capabilities in the task's order
(Firefighting: ``water_capacity, acceleration``; Mining: ``concrete_capacity, lumber_capacity``). A
:class:`TeamSet` is either

* a **pool** ``[P, m]`` of robots: a team is ``team_size`` robots drawn without replacement, in random order
  (the paper's Firefighting training distribution), or
* a list of explicit **teams** ``[T, N, m]``: a team is one row drawn uniformly, member order kept
  (Mining training, every test table; ref. 16).

The paper's appendix tables ship as YAML files in ``cashmarl/tasks/data/`` (:func:`builtin_teams`); users load
their own with :func:`load_teams` (YAML or JSON, same format) and export/edit with :func:`save_teams`.
Every malformed file is rejected with a one-line ``ValueError`` naming the bad value and what is allowed.

References:
  Fu et al., "Capability-Aware Shared Hypernetworks for Flexible Heterogeneous Multi-Robot Coordination",
  CoRL 2025, Appendix "Capability Sampling Details" and "Training on Larger Teams" (team tables).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import itertools
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from cashmarl.io import atomic_write_text, load_yaml, read_text
from cashmarl.tasks.registry import TaskTable
from cashmarl.tasks.registry import task_entry as _task_entry

__all__ = [
    "CAPABILITY_NAMES",
    "DEFAULT_NUM_AGENTS",
    "SPLITS",
    "TeamSet",
    "builtin_team_file",
    "builtin_teams",
    "load_teams",
    "team_file_name",
    "per_seed_teams",
    "resolve_teams",
    "save_teams",
    "teamset_from_mapping",
    "teamset_to_mapping",
    "teamset_to_yaml",
]

# Per registered task: its capability names in the order of its tables (Firefighting: water_capacity, acceleration;
# Mining: concrete_capacity, lumber_capacity, material 0 = concrete; Material Transport: speed, capacity; Predator
# Capture Prey: sensing_radius, capture_radius), its default team size and the team sizes with built-in tables (the
# paper's 3 / 4 robots, and 12 for its "Training on Larger Teams" appendix).
CAPABILITY_NAMES: Mapping[str, tuple[str, ...]] = TaskTable(lambda entry: entry.capability_names)
DEFAULT_NUM_AGENTS: Mapping[str, int] = TaskTable(lambda entry: entry.default_num_agents)
_BUILTIN_NUM_AGENTS: Mapping[str, tuple[int, ...]] = TaskTable(lambda entry: entry.team_sizes)

# Split names accepted by `builtin_teams`; aliases map to the stored table.
# "train-reference" is the reference code's training distribution (ref. 1, 23): Firefighting samples
# `choice(num_agents)` from the first N pool entries only, i.e. one fixed team in random order; Mining's
# reference training distribution already equals the paper table.
SPLITS: dict[str, str] = {
    "train": "train",
    "id": "train",
    "in-distribution": "train",
    "test": "test",
    "ood": "test",
    "out-of-distribution": "test",
    "train-reference": "train-reference",
    # The training teams that can succeed in every episode (the task's `feasible_teams`; Firefighting only): of
    # the whole pool's 3-robot teams, the half that can cover two fires of any strength drawn.
    "train-feasible": "train-feasible",
    # Fresh draws of the test-team generator (cashmarl.tasks.generators), for choosing hyperparameters without
    # looking at the paper's test table; 3-robot Firefighting and 4-robot Mining only.
    "validation": "validation",
}

_FILE_KEYS = ("task", "split", "description", "capabilities", "team_size", "pool", "teams")
_EXTENSIONS = (".yaml", ".yml", ".json")
_CANDIDATES_PER_SEED = 100  # per_seed_teams: redraws per seed to find a team no other seed has
_MAX_ORDERED_DRAWS = 100_000  # TeamSet.select: ordered teams a pool may expand to


def _fail(where: str, message: str) -> ValueError:
    """A one-line ValueError prefixed by where the bad value came from."""
    return ValueError(" ".join(f"{where}: {message}".split()))


@dataclasses.dataclass(frozen=True, eq=False)
class TeamSet:
    """A validated distribution of teams for one task (a robot pool or explicit teams).

    Attributes:
      task: ``"firefighting"`` or ``"mining"``.
      capability_names: the capability fields, in the task's order (see :data:`CAPABILITY_NAMES`).
      team_size: ``N``, robots per team.
      pool: ``[P, m]`` robots (``P >= N``); a team is ``N`` of them drawn without replacement, random order.
      teams: ``[T, N, m]`` explicit teams; a team is one row drawn uniformly, member order kept.
      split: informational tag (``"train"``, ``"test"``, ...), carried into saved files.
      description: free text, carried into saved files.
      source: where the set was loaded from (used in error messages); not saved.

    Exactly one of ``pool`` / ``teams`` is set. Arrays are stored read-only as float64 (the decimal table values);
    :meth:`sample` and :meth:`enumerate` return float32.
    """

    task: str
    capability_names: tuple[str, ...]
    team_size: int
    pool: np.ndarray | None
    teams: np.ndarray | None
    split: str | None = None
    description: str = ""
    source: str = "TeamSet"

    def __post_init__(self):
        where = self.source
        if not isinstance(self.task, str) or self.task not in CAPABILITY_NAMES:
            raise _fail(where, f"unknown task {self.task!r}; allowed: {', '.join(CAPABILITY_NAMES)}")
        allowed = CAPABILITY_NAMES[self.task]
        if tuple(self.capability_names) != allowed:
            raise _fail(
                where,
                f"capability_names {tuple(self.capability_names)!r} do not match task {self.task!r}; "
                f"expected {allowed!r}",
            )
        object.__setattr__(self, "capability_names", allowed)
        if (self.pool is None) == (self.teams is None):
            raise _fail(where, "exactly one of 'pool' or 'teams' must be given (got "
                        + ("both" if self.pool is not None else "neither") + ")")
        if isinstance(self.team_size, bool) or not isinstance(self.team_size, (int, np.integer)) \
                or self.team_size < 1:
            raise _fail(where, f"team_size must be a positive integer, got {self.team_size!r}")
        object.__setattr__(self, "team_size", int(self.team_size))
        m = len(allowed)
        if self.pool is not None:
            pool = _frozen_array(self.pool, where)
            if pool.ndim != 2 or pool.shape[1] != m:
                raise _fail(where, f"pool must have shape [P, {m}], got {list(pool.shape)}")
            if pool.shape[0] < self.team_size:
                raise _fail(where, f"pool has {pool.shape[0]} robots, fewer than team_size {self.team_size}; "
                            "a team is drawn without replacement, so the pool needs at least team_size robots")
            _check_values(pool, where, "pool")
            object.__setattr__(self, "pool", pool)
        else:
            teams = _frozen_array(self.teams, where)
            if teams.ndim != 3 or teams.shape[2] != m:
                raise _fail(where, f"teams must have shape [T, N, {m}], got {list(teams.shape)}")
            if teams.shape[0] == 0:
                raise _fail(where, "teams is empty; give at least one team")
            if teams.shape[1] != self.team_size:
                raise _fail(where, f"teams have {teams.shape[1]} robots each but team_size is {self.team_size}")
            _check_values(teams, where, "teams")
            object.__setattr__(self, "teams", teams)

    # -- identity: by content, so an env holding a TeamSet can be a static (hashed) jit argument --
    def _key(self):
        data = self.pool if self.pool is not None else self.teams
        return (self.task, self.team_size, self.pool is not None, data.shape, data.tobytes())

    def __eq__(self, other):
        return isinstance(other, TeamSet) and self._key() == other._key()

    def __hash__(self):
        return hash(self._key())

    def __repr__(self):
        kind = f"pool of {self.pool.shape[0]}" if self.pool is not None else f"{self.teams.shape[0]} teams"
        return (f"TeamSet(task={self.task!r}, split={self.split!r}, team_size={self.team_size}, {kind}, "
                f"capabilities={self.capability_names})")

    @property
    def num_capabilities(self) -> int:
        return len(self.capability_names)

    @property
    def num_teams(self) -> int | None:
        """``T`` for explicit teams, ``None`` for pools."""
        return None if self.teams is None else int(self.teams.shape[0])

    @property
    def is_pool(self) -> bool:
        return self.pool is not None

    def robots(self) -> np.ndarray:
        """Every robot the set can field, ``[R, m]`` float64 (pool rows, or all team members)."""
        if self.pool is not None:
            return self.pool
        return self.teams.reshape(-1, self.num_capabilities)

    def sample_indices(self, key) -> jnp.ndarray:
        """Which robots/team :meth:`sample` picks for ``key``: ``[N]`` pool rows, or a scalar team index. jit-able."""
        if self.pool is not None:
            # Whole pool, without replacement, random order: the paper's intended training sampling
            # (ref. 1); the reference drew from `arange(N)` instead (split "train-reference").
            return jax.random.choice(key, self.pool.shape[0], (self.team_size,), replace=False)
        return jax.random.randint(key, (), 0, self.teams.shape[0])

    def sample(self, key) -> jnp.ndarray:
        """One team ``[N, m]`` float32 for ``key``; jit- and vmap-able (the arrays are compile-time constants)."""
        index = self.sample_indices(key)
        if self.pool is not None:
            return jnp.asarray(self.pool, jnp.float32)[index]
        return jnp.asarray(self.teams, jnp.float32)[index]

    def select(self, keep, *, split: str | None = None, description: str = "",
               max_draws: int = _MAX_ORDERED_DRAWS) -> TeamSet:
        """The teams of this set for which ``keep(team [N, m] float64) -> bool`` holds, as explicit teams.

        A pool becomes every ordered draw of ``N`` of its robots (``P! / (P - N)!`` of them, duplicate robots counted
        as drawn), so that sampling the result uniformly equals sampling the pool and keeping what passes. Explicit
        teams keep their order. One-line ValueError if the pool has more than ``max_draws`` ordered draws or no team
        passes.
        """
        if self.pool is not None:
            count = math.perm(self.pool.shape[0], self.team_size)
            if count > max_draws:
                raise _fail(self.source, f"a pool of {self.pool.shape[0]} robots has {count:,} ordered teams of "
                            f"{self.team_size}, more than the {max_draws:,} select() enumerates; give explicit teams")
            candidates = self.pool[np.array(list(itertools.permutations(range(self.pool.shape[0]),
                                                                         self.team_size)))]
        else:
            candidates = self.teams
        kept = np.array([bool(keep(team)) for team in candidates], bool)
        if not kept.any():
            raise _fail(self.source, f"no team of the {len(candidates)} passes the selection")
        return TeamSet(self.task, self.capability_names, self.team_size, None, candidates[kept],
                       split=split if split is not None else self.split,
                       description=description or self.description, source=f"{self.source} (selected)")

    def every_order(self, *, max_teams: int = _MAX_ORDERED_DRAWS) -> TeamSet:
        """Every member order of every explicit team, as explicit teams ``[T · N!, N, m]``.

        Order-major: the first ``T`` rows are the teams as listed, the next ``T`` every team in its second order
        (``itertools.permutations`` order), and so on, so that cycling evaluation episodes over the rows visits
        every team equally whatever the episode count, and ``T · N!`` episodes play each (team, order) once. What a
        policy loses here against the listed order is what it owes to how the table numbers the robots. A pool
        already draws its members in random order and is returned unchanged. One-line ValueError past
        ``max_teams`` rows.
        """
        if self.teams is None:
            return self
        count = self.teams.shape[0] * math.factorial(self.team_size)
        if count > max_teams:
            raise _fail(self.source, f"every member order of {self.teams.shape[0]} teams of {self.team_size} robots "
                        f"is {count:,} teams, more than the {max_teams:,} allowed")
        orders = np.array(list(itertools.permutations(range(self.team_size))))  # [N!, N], identity first
        rows = self.teams[:, orders].transpose(1, 0, 2, 3).reshape(count, self.team_size, -1)
        return TeamSet(self.task, self.capability_names, self.team_size, None, rows, split=self.split,
                       description=f"{self.description} (every member order)".strip(), source=self.source)

    def enumerate(self) -> jnp.ndarray:
        """All explicit teams ``[T, N, m]`` float32, in table order (for deterministic evaluation)."""
        if self.teams is None:
            raise _fail(self.source, "enumerate() needs explicit 'teams'; this set is a pool (draw teams with "
                        "sample() or per_seed_teams())")
        return jnp.asarray(self.teams, jnp.float32)

    def fixed(self, index_or_array) -> TeamSet:
        """A one-team set: ``teams[index]`` of this set, or an explicit ``[N, m]`` array for this task.

        INDV / RNN-ID train each seed on one fixed team (ref. 57, 58); see :func:`per_seed_teams`.
        """
        if isinstance(index_or_array, (int, np.integer)) and not isinstance(index_or_array, bool):
            if self.teams is None:
                raise _fail(self.source, f"fixed({index_or_array}) needs explicit 'teams'; for a pool pass an "
                            "[N, m] array (e.g. from per_seed_teams())")
            if not -self.teams.shape[0] <= index_or_array < self.teams.shape[0]:
                raise _fail(self.source, f"team index {index_or_array} out of range; "
                            f"allowed 0..{self.teams.shape[0] - 1}")
            team = self.teams[int(index_or_array)]
        else:
            team = np.asarray(index_or_array, dtype=np.float64)
            if team.ndim != 2 or team.shape[1] != self.num_capabilities:
                raise _fail(self.source, f"a fixed team must have shape [N, {self.num_capabilities}], "
                            f"got {list(team.shape)}")
        return TeamSet(self.task, self.capability_names, team.shape[0], None, team[None],
                       split=self.split, description=self.description, source=f"{self.source} (fixed team)")


def _frozen_array(values, where: str) -> np.ndarray:
    try:
        array = np.array(values, dtype=np.float64)  # copy: the caller's array cannot change ours
    except (TypeError, ValueError) as error:
        raise _fail(where, f"team values are not numeric: {error}") from None
    array.setflags(write=False)
    return array


def _check_values(array: np.ndarray, where: str, what: str) -> None:
    """Reject NaN/inf and negative capabilities, naming the first offending entry."""
    bad = ~np.isfinite(array)
    if bad.any():
        position = tuple(int(i) for i in np.argwhere(bad)[0])
        raise _fail(where, f"{what}{list(position)} is {float(array[position])!r}; capabilities must be finite numbers")
    negative = array < 0
    if negative.any():
        position = tuple(int(i) for i in np.argwhere(negative)[0])
        raise _fail(where, f"{what}{list(position)} is {float(array[position])!r}; capabilities must be >= 0")


# ----------------------------------------------------------------------------------------------- parsing


def _parse_number(value: Any, where: str, label: str) -> float:
    # bool is an int subclass; strings like "0.3" are almost always a quoting mistake: reject both.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(where, f"{label} is {value!r}; capabilities must be numbers")
    number = float(value)
    if not math.isfinite(number):
        raise _fail(where, f"{label} is {number!r}; capabilities must be finite numbers")
    if number < 0:
        raise _fail(where, f"{label} is {number!r}; capabilities must be >= 0")
    return number


def _parse_robot(robot: Any, names: tuple[str, ...], declared: tuple[str, ...] | None, where: str,
                 label: str) -> list[float]:
    """One robot: a mapping ``{name: value}`` (any key order), or a list in the file's ``capabilities`` order."""
    if isinstance(robot, Mapping):
        unknown = [k for k in robot if k not in names]
        if unknown:
            raise _fail(where, f"{label} has unknown capability field {unknown[0]!r}; allowed: {', '.join(names)}")
        missing = [n for n in names if n not in robot]
        if missing:
            raise _fail(where, f"{label} is missing capability field {missing[0]!r}; required: {', '.join(names)}")
        return [_parse_number(robot[n], where, f"{label} {n}") for n in names]
    if isinstance(robot, Sequence) and not isinstance(robot, str):
        if declared is None:
            raise _fail(where, f"{label} is a list {list(robot)!r}; give named fields ({', '.join(names)}) or "
                        "declare their order with a top-level 'capabilities' list")
        if len(robot) != len(declared):
            raise _fail(where, f"{label} has {len(robot)} values {list(robot)!r}; expected {len(declared)} "
                        f"({', '.join(declared)})")
        by_name = {n: _parse_number(v, where, f"{label} {n}") for n, v in zip(declared, robot)}
        return [by_name[n] for n in names]
    raise _fail(where, f"{label} is {robot!r}; a robot is a mapping like "
                + "{" + ", ".join(f"{n}: 0.1" for n in names) + "}")


def _parse_robot_list(items: Any, names, declared, where: str, label: str) -> list[list[float]]:
    if not isinstance(items, Sequence) or isinstance(items, (str, Mapping)):
        raise _fail(where, f"{label} must be a list of robots, got {items!r}")
    if len(items) == 0:
        raise _fail(where, f"{label} is empty; give at least one robot")
    return [_parse_robot(r, names, declared, where, f"{label} robot {i}") for i, r in enumerate(items)]


def teamset_from_mapping(data: Any, *, task: str | None = None, source: str = "team data") -> TeamSet:
    """Validate a parsed team file (``dict``) into a :class:`TeamSet`; see docs/teams.md for the format."""
    where = source
    if not isinstance(data, Mapping):
        raise _fail(where, f"expected a mapping with keys {', '.join(_FILE_KEYS)}, got {type(data).__name__}")
    unknown = [k for k in data if k not in _FILE_KEYS]
    if unknown:
        raise _fail(where, f"unknown field {unknown[0]!r}; allowed fields: {', '.join(_FILE_KEYS)}")

    file_task = data.get("task")
    if file_task is None and task is None:
        raise _fail(where, f"missing field 'task'; allowed: {', '.join(CAPABILITY_NAMES)}")
    if file_task is not None and (not isinstance(file_task, str) or file_task not in CAPABILITY_NAMES):
        raise _fail(where, f"unknown task {file_task!r}; allowed: {', '.join(CAPABILITY_NAMES)}")
    if task is not None and (not isinstance(task, str) or task not in CAPABILITY_NAMES):
        raise _fail(where, f"unknown task {task!r}; allowed: {', '.join(CAPABILITY_NAMES)}")
    if file_task is not None and task is not None and file_task != task:
        raise _fail(where, f"file is for task {file_task!r} but task {task!r} was requested")
    task = file_task if file_task is not None else task
    names = CAPABILITY_NAMES[task]

    declared = data.get("capabilities")
    if declared is not None:
        if isinstance(declared, str) or not isinstance(declared, Sequence):
            raise _fail(where, f"'capabilities' must be a list of names, got {declared!r}")
        declared = tuple(declared)
        for name in declared:
            if not isinstance(name, str) or name not in names:
                raise _fail(where, f"unknown capability {name!r} in 'capabilities'; allowed for {task}: "
                            f"{', '.join(names)}")
        for name in names:
            if name not in declared:
                raise _fail(where, f"'capabilities' is missing {name!r}; required for {task}: {', '.join(names)}")
        if len(set(declared)) != len(declared):
            raise _fail(where, f"'capabilities' repeats a name: {list(declared)!r}")

    has_pool, has_teams = "pool" in data, "teams" in data
    if has_pool == has_teams:
        raise _fail(where, "give exactly one of 'pool' (robots to draw teams from) or 'teams' (explicit teams); "
                    + ("got both" if has_pool else "got neither"))

    team_size = data.get("team_size")
    if team_size is not None and (isinstance(team_size, bool) or not isinstance(team_size, int) or team_size < 1):
        raise _fail(where, f"team_size must be a positive integer, got {team_size!r}")

    split = data.get("split")
    if split is not None and not isinstance(split, str):
        raise _fail(where, f"'split' must be a string, got {split!r}")
    description = data.get("description") or ""
    if not isinstance(description, str):
        raise _fail(where, f"'description' must be a string, got {description!r}")

    if has_pool:
        if team_size is None:
            raise _fail(where, "a 'pool' needs 'team_size' (how many robots form a team)")
        pool = _parse_robot_list(data["pool"], names, declared, where, "pool")
        if len(pool) < team_size:
            raise _fail(where, f"pool has {len(pool)} robots, fewer than team_size {team_size}; teams are drawn "
                        "without replacement")
        return TeamSet(task, names, team_size, np.array(pool), None, split=split, description=description,
                       source=source)

    raw_teams = data["teams"]
    if not isinstance(raw_teams, Sequence) or isinstance(raw_teams, (str, Mapping)):
        raise _fail(where, f"'teams' must be a list of teams (each a list of robots), got {raw_teams!r}")
    if len(raw_teams) == 0:
        raise _fail(where, "'teams' is empty; give at least one team")
    teams = [_parse_robot_list(t, names, declared, where, f"team {i}") for i, t in enumerate(raw_teams)]
    # team_size may be inferred from explicit teams; every team must then have that many robots.
    expected = team_size if team_size is not None else len(teams[0])
    for i, team in enumerate(teams):
        if len(team) != expected:
            origin = f"team_size is {expected}" if team_size is not None else f"team 0 has {expected}"
            raise _fail(where, f"team {i} has {len(team)} robots but {origin}; every team must have the same "
                        "number of robots")
    return TeamSet(task, names, expected, None, np.array(teams), split=split, description=description,
                   source=source)


def load_teams(source, *, task: str | None = None) -> TeamSet:
    """Load and validate a team file (``.yaml``/``.yml``/``.json`` path) or an already-parsed mapping.

    Args:
      source: a path, or a mapping with the file's fields (``task``, ``team_size``, ``pool`` | ``teams``, ...).
      task: if given, the file must be for this task; a file without a ``task`` field takes it from here.

    Raises:
      ValueError: one line naming the bad value and what is allowed.
    """
    if isinstance(source, TeamSet):
        if task is not None and source.task != task:
            raise _fail(source.source, f"team set is for task {source.task!r} but task {task!r} was requested")
        return source
    if isinstance(source, Mapping):
        return teamset_from_mapping(source, task=task, source="team data")
    if not isinstance(source, (str, os.PathLike)):
        raise ValueError(f"team source must be a path or a mapping, got {type(source).__name__}")
    path = Path(source)
    where = team_file_name(path)
    if path.suffix == "" and not path.is_file():
        raise ValueError(f"teams {str(source)!r} is neither a built-in team set ({', '.join(SPLITS)}) nor a team "
                         f"file ending in {', '.join(_EXTENSIONS)}")
    if path.suffix.lower() not in _EXTENSIONS:
        raise _fail(where, f"unsupported extension {path.suffix or '(none)'!r}; allowed: {', '.join(_EXTENSIONS)}")
    if path.is_dir():
        raise _fail(where, "is a directory, not a file")
    if not path.is_file():
        raise _fail(where, "file not found")
    text = read_text(path, what="team file")  # binary or unreadable: one line naming the file
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else load_yaml(text)
    except json.JSONDecodeError as error:
        raise _fail(where, f"cannot parse JSON: {error.msg} at line {error.lineno}, column {error.colno}") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        problem = getattr(error, "problem", None) or str(error)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise _fail(where, f"cannot parse YAML: {problem}{at}") from None
    if data is None:
        raise _fail(where, "file is empty")
    return teamset_from_mapping(data, task=task, source=where)


# ------------------------------------------------------------------------------------------------ saving


def _format_robot(robot: np.ndarray, names: tuple[str, ...]) -> str:
    # repr(float) is the shortest string that round-trips, so saved tables read like the paper's.
    return "{" + ", ".join(f"{n}: {float(v)!r}" for n, v in zip(names, robot)) + "}"


def teamset_to_yaml(teamset: TeamSet) -> str:
    """The human-readable YAML text of a team set (one robot per line, named fields)."""
    names = teamset.capability_names
    lines = ["# cashmarl team file (format: docs/teams.md)", f"task: {teamset.task}"]
    if teamset.split is not None:
        lines.append(f"split: {json.dumps(teamset.split)}")
    if teamset.description:
        lines.append(f"description: {json.dumps(teamset.description)}")  # JSON strings are valid YAML
    lines += [f"capabilities: [{', '.join(names)}]", f"team_size: {teamset.team_size}"]
    if teamset.pool is not None:
        lines.append("pool:")
        lines += [f"  - {_format_robot(r, names)}  # robot {i}" for i, r in enumerate(teamset.pool)]
    else:
        lines.append("teams:")
        for t, team in enumerate(teamset.teams):
            lines.append(f"  # team {t}")
            for i, robot in enumerate(team):
                lines.append(("  - - " if i == 0 else "    - ") + _format_robot(robot, names))
    return "\n".join(lines) + "\n"


def teamset_to_mapping(teamset: TeamSet) -> dict:
    """The file fields of a team set as plain Python data (what the JSON format holds)."""
    names = teamset.capability_names
    data: dict[str, Any] = {"task": teamset.task}
    if teamset.split is not None:
        data["split"] = teamset.split
    if teamset.description:
        data["description"] = teamset.description
    data["capabilities"] = list(names)
    data["team_size"] = teamset.team_size

    def robot(r):
        return {n: float(v) for n, v in zip(names, r)}

    if teamset.pool is not None:
        data["pool"] = [robot(r) for r in teamset.pool]
    else:
        data["teams"] = [[robot(r) for r in team] for team in teamset.teams]
    return data


def save_teams(teamset: TeamSet, path) -> Path:
    """Write ``teamset`` to ``path`` (format from the extension: ``.yaml``/``.yml``/``.json``), atomically.

    The file is written to a temporary sibling and renamed, so a crash never leaves a half-written table.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in _EXTENSIONS:
        raise _fail(f"team file '{path}'", f"unsupported extension {path.suffix or '(none)'!r}; "
                    f"allowed: {', '.join(_EXTENSIONS)}")
    text = (json.dumps(teamset_to_mapping(teamset), indent=2) + "\n") if suffix == ".json" \
        else teamset_to_yaml(teamset)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(path, text)


# ---------------------------------------------------------------------------------------------- builtins


def _check_task_and_size(task: str, num_agents: int | None) -> int:
    if not isinstance(task, str) or task not in CAPABILITY_NAMES:
        raise ValueError(f"unknown task {task!r}; allowed: {', '.join(CAPABILITY_NAMES)}")
    if num_agents is None:
        return DEFAULT_NUM_AGENTS[task]
    if num_agents not in _BUILTIN_NUM_AGENTS[task]:
        allowed = ", ".join(str(n) for n in _BUILTIN_NUM_AGENTS[task])
        raise ValueError(f"no built-in {task} teams for num_agents={num_agents!r}; allowed: {allowed} "
                         "(pass your own team file for other sizes)")
    return int(num_agents)


_PACKAGE_ROOT = Path(__file__).resolve().parents[1]


def team_file_name(path) -> str:
    """How records and messages name a team file: ``team file 'cashmarl/tasks/data/mining_4_test.yaml'`` for one
    inside the installed package (so evaluation JSON and reports written from it read the same on every machine),
    else ``team file '<path as given>'``."""
    try:
        inside = Path(path).resolve().relative_to(_PACKAGE_ROOT)
    except ValueError:
        return f"team file '{path}'"
    return f"team file 'cashmarl/{inside.as_posix()}'"


def builtin_team_file(task: str, split: str, num_agents: int | None = None):
    """Where a built-in table comes from: the source registered for it (a packaged YAML file, an
    ``importlib.resources`` Traversable, for the built-in tasks; a path, a mapping or a TeamSet for others)."""
    num_agents = _check_task_and_size(task, num_agents)
    if not isinstance(split, str) or split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; allowed: {', '.join(SPLITS)}")
    stored = "train" if SPLITS[split] in ("train-reference", "train-feasible") else SPLITS[split]
    tables = _task_entry(task).teams[num_agents]
    if stored not in tables:
        having = [f"{t} ({n})" for t in CAPABILITY_NAMES for n, splits in _task_entry(t).teams.items()
                  if stored in splits]
        raise ValueError(f"no built-in {task} {split!r} teams for num_agents={num_agents}; the {stored} split "
                         f"exists for {', '.join(having)} only")
    return tables[stored]


def builtin_teams(task: str, split: str, num_agents: int | None = None) -> TeamSet:
    """A registered task's built-in table for ``split`` / team size (the paper's appendix tables for Firefighting,
    3 or 12 robots, and Mining, 4 or 12 robots).

    Splits: ``train`` (= ``id``), ``test`` (= ``ood``), and ``train-reference`` — the reference code's training
    distribution. For a pool (Firefighting) that is the first ``N`` pool robots in random order (the reference code
    samples ``choice(num_agents)``; for N=12 this is our inference, the code has no 12-robot Firefighting); for
    explicit teams (Mining) it is the training table itself.
    """
    source = builtin_team_file(task, split, num_agents)
    if isinstance(source, (str, os.PathLike, Mapping, TeamSet)):
        teamset = load_teams(source, task=task)
    else:  # an importlib.resources Traversable (a file inside the installed package)
        with importlib.resources.as_file(source) as path:
            teamset = load_teams(path, task=task)
    if SPLITS[split] == "train-reference" and teamset.pool is not None:
        n = teamset.team_size
        teamset = TeamSet(task, teamset.capability_names, n, teamset.pool[:n], None, split="train-reference",
                          description=f"reference-code training distribution: the first {n} robots of the "
                                      "training pool, in random order (the reference code's sampling)",
                          source=f"{teamset.source} (train-reference)")
    elif SPLITS[split] == "train-reference":
        teamset = dataclasses.replace(teamset, split="train-reference")
    elif SPLITS[split] == "train-feasible":
        feasible_teams = getattr(_task_entry(task).env_class, "feasible_teams", None)
        if feasible_teams is None:
            raise ValueError(f"task {task!r} defines no feasible_teams rule, so it has no 'train-feasible' split; "
                             "use 'train' or a team file")
        teamset = feasible_teams(teamset)
    return teamset


def resolve_teams(spec, task: str, num_agents: int | None = None) -> TeamSet:
    """Turn a user's team choice into a TeamSet: a split name, a file path, a mapping or a TeamSet.

    ``num_agents``, if given, must equal the set's team size (a split name picks the table of that size). A task
    class with its own ``resolve_teams(spec, num_agents)`` (the Robotarium tasks: capability-set files and their
    ``deployment`` split) resolves its teams itself.
    """
    own = getattr(_task_entry(task).env_class, "resolve_teams", None)
    if own is not None:
        return own(spec, num_agents)
    if isinstance(spec, str) and spec in SPLITS:  # a split name wins over a same-named relative file
        return builtin_teams(task, spec, num_agents)
    teamset = load_teams(spec, task=task)
    if num_agents is not None and teamset.team_size != num_agents:
        raise _fail(teamset.source, f"team_size {teamset.team_size} does not match num_agents={num_agents}")
    return teamset


def per_seed_teams(teamset: TeamSet, num_seeds: int, key) -> jnp.ndarray:
    """One fixed team per training seed, ``[S, N, m]`` float32, drawn from ``teamset`` (INDV / RNN-ID).

    The paper trains "each seed on a single unique multi-robot team"; the reference used one team for all seeds
    (ref. 57). Explicit teams are dealt without replacement (a shuffled table, reshuffled once exhausted);
    pool teams are drawn per seed, redrawing (up to 100 times) a team some earlier seed already has, so seeds
    get distinct teams whenever the pool allows it. Deterministic per ``key``; runs on the host (setup code).
    """
    if isinstance(num_seeds, bool) or not isinstance(num_seeds, (int, np.integer)) or num_seeds < 1:
        raise ValueError(f"num_seeds must be a positive integer, got {num_seeds!r}")
    if teamset.teams is not None:
        total = teamset.teams.shape[0]
        rounds = -(-num_seeds // total)
        keys = jax.random.split(key, rounds)
        order = np.concatenate([np.asarray(jax.random.permutation(k, total)) for k in keys])[:num_seeds]
        return jnp.asarray(teamset.teams[order], jnp.float32)
    # All candidate draws in one vmapped call (setup code: keep it to one dispatch), then pick on the host.
    candidate_keys = jax.random.split(key, num_seeds * _CANDIDATES_PER_SEED)
    if hasattr(teamset, "sample_indices"):  # a pool: robots drawn by index
        candidates = np.asarray(jax.vmap(teamset.sample_indices)(candidate_keys))
        candidates = teamset.pool[candidates.reshape(num_seeds, _CANDIDATES_PER_SEED, teamset.team_size)]
    else:  # a distribution of whole teams (cashmarl.tasks.capability_sets.CapabilitySets)
        candidates = np.asarray(jax.vmap(teamset.sample)(candidate_keys)).reshape(
            num_seeds, _CANDIDATES_PER_SEED, teamset.team_size, -1)
    chosen: list[np.ndarray] = []
    seen: set[bytes] = set()
    for seed_candidates in candidates:
        # first candidate no earlier seed has; if the pool allows no new team, reuse the first candidate
        team = next((c for c in seed_candidates if c.tobytes() not in seen), seed_candidates[0])
        seen.add(team.tobytes())
        chosen.append(team)
    return jnp.asarray(np.stack(chosen), jnp.float32)
