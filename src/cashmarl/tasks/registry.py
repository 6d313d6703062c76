"""``cashmarl.make`` and ``cashmarl.expert_policy``: build a task by name with a team choice and options."""

from __future__ import annotations

import inspect

from cashmarl.tasks.firefighting import Firefighting
from cashmarl.tasks.mining import Mining
from cashmarl.tasks.robotarium.material_transport import MaterialTransport
from cashmarl.tasks.robotarium.predator_capture_prey import PredatorCapturePrey

TASKS = {
    "firefighting": Firefighting,
    "mining": Mining,
    "material_transport": MaterialTransport,
    "predator_capture_prey": PredatorCapturePrey,
}


def _task_class(name: str):
    if not isinstance(name, str) or name.lower() not in TASKS:
        raise ValueError(f"unknown task {name!r}; allowed: {', '.join(TASKS)}")
    return TASKS[name.lower()]


def make(name: str, teams="train", **options):
    """Build a task environment.

    Args:
      name: ``"firefighting"`` or ``"mining"``.
      teams: ``"train"`` / ``"test"`` (the paper's tables for the team size; also ``"train-reference"``, the
        reference code's training distribution), a path to a team file (``.yaml``/``.yml``/``.json``), a mapping
        with a team file's fields, or a :class:`~cashmarl.tasks.teams.TeamSet`.
      **options: ``num_agents`` (default 3 Firefighting / 4 Mining, or the team set's size), ``neighbours``
        (k-NN observation; ``num_agents=12, neighbours=3`` is the paper's 12-robot variant) and any keyword of
        the task class (:class:`~cashmarl.tasks.firefighting.Firefighting`,
        :class:`~cashmarl.tasks.mining.Mining`).

    Example::

        env = cashmarl.make("mining", teams="test", num_agents=12, neighbours=3)
    """
    from cashmarl.tasks.teams import resolve_teams

    cls = _task_class(name)
    allowed = [p for p in inspect.signature(cls.__init__).parameters if p not in ("self", "teams")]
    unknown = [k for k in options if k not in allowed]
    if unknown:
        raise ValueError(f"unknown option {unknown[0]!r} for task {cls.name!r}; allowed: {', '.join(allowed)}")
    num_agents = options.pop("num_agents", None)
    # Robotarium tasks resolve their own splits (capability-set files); the others use the TeamSet loader.
    resolver = getattr(cls, "resolve_teams", None)
    team_set = resolver(teams, num_agents) if resolver else resolve_teams(teams, cls.name, num_agents)
    return cls(teams=team_set, num_agents=team_set.team_size, **options)


def expert_policy(name: str, **options):
    """The hand-coded expert of a task: a jit-able ``policy(key, state) -> {agent: action}``.

    Options: Firefighting ``assignment="all"`` (every robot→fire assignment, default) or ``"reference"`` (the
    reference's set-partition enumeration); see :mod:`cashmarl.tasks.experts`.
    """
    from cashmarl.tasks import experts
    from cashmarl.tasks.robotarium import experts as robotarium_experts

    cls = _task_class(name)
    factory = {
        "firefighting": experts.firefighting_expert,
        "mining": experts.mining_expert,
        "material_transport": robotarium_experts.material_transport_expert,
        "predator_capture_prey": robotarium_experts.predator_capture_prey_expert,
    }[cls.name]
    allowed = [p for p in inspect.signature(factory).parameters]
    unknown = [k for k in options if k not in allowed]
    if unknown:
        raise ValueError(f"unknown option {unknown[0]!r} for the {cls.name} expert; allowed: {', '.join(allowed) or 'none'}")
    return factory(**options)
