"""What Material Transport and Predator Capture Prey share: waypoint actions, the simulator inner loop, the
absorbing end of an episode, and their team distributions (capability sets or explicit team files).

Episodes keep the task contract's fixed length (``max_steps``; ``dones`` on the last step): where MARBLER ends an
episode early (task solved, collision, boundary) the state becomes *absorbing* — robots frozen, reward 0, the
metrics of the terminating step kept — so returns and makespans equal MARBLER's (docs/deviations.md).
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from cashmarl.tasks.base import CapabilityEnv
from cashmarl.tasks.capability_sets import CapabilitySets, capability_sets_from_mapping, read_team_file
from cashmarl.tasks.robotarium import core

# MARBLER's navigable goal box (LEFT, RIGHT, UP, DOWN): waypoints are clipped into it.
GOAL_BOX = (-1.4, 1.4, -0.9, 0.9)
# Action index -> unit direction, MARBLER's order: 0 left (-x), 1 right (+x), 2 up (-y), 3 down (+y), 4 no-op.
ACTION_DIRECTIONS = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0], [0.0, 0.0]], np.float32)
NO_OP = 4
SPLITS = ("train", "test", "deployment")


def waypoints(positions: jax.Array, actions: jax.Array, step_lengths: jax.Array) -> jax.Array:
    """``[N, 2]`` goals: each robot's position moved ``step_length`` along its action, clipped to the goal box."""
    goals = positions + jnp.asarray(ACTION_DIRECTIONS)[actions] * step_lengths[:, None]
    return jnp.stack([jnp.clip(goals[:, 0], GOAL_BOX[0], GOAL_BOX[1]),
                      jnp.clip(goals[:, 1], GOAL_BOX[2], GOAL_BOX[3])], axis=-1)


def absorb(terminated: jax.Array, frozen, stepped):
    """Keep ``frozen`` (with its step counter advanced) once the episode has terminated, else ``stepped``."""
    frozen = frozen.replace(step=stepped.step)
    return jax.tree.map(lambda old, new: jnp.where(terminated, old, new), frozen, stepped)


class RobotariumTask(CapabilityEnv):
    """Base of the Robotarium tasks. A subclass sets ``name``, ``capability_names``, ``default_num_agents``,
    ``update_frequency`` and the usual :class:`~cashmarl.tasks.base.CapabilityEnv` hooks; its state has
    ``poses [N, 3]`` (``agent_pos`` is a property), ``terminated`` and ``makespan``.
    """

    default_num_agents: int = 4
    update_frequency: int = 1

    def _make_tracking(self, barrier, stop_on_violation: bool) -> core.WaypointTracking:
        return core.WaypointTracking(update_frequency=self.update_frequency, barrier=barrier,
                                     stop_on_violation=stop_on_violation)

    # ---- drawing (used by cashmarl render; matplotlib is imported by the caller)
    def draw_frame(self, ax, state) -> str:
        """Draw one (host, NumPy) state on a matplotlib ``ax``: the arena, the task's zones, the robots with their
        headings and capabilities. Returns a one-line legend."""
        from matplotlib.patches import Rectangle

        x0, x1, y0, y1 = core.ARENA
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="black", linewidth=1.5))
        legend = self._draw_task(ax, state)
        poses = np.asarray(state.poses)
        ax.scatter(poses[:, 0], poses[:, 1], s=120, c="#1f77b4", edgecolors="black", zorder=3)
        ax.quiver(poses[:, 0], poses[:, 1], np.cos(poses[:, 2]), np.sin(poses[:, 2]), scale=25, width=0.004,
                  zorder=4)
        for i, (pose, caps) in enumerate(zip(poses, np.asarray(state.capabilities))):
            label = f"{i}: " + ", ".join(f"{value:g}" for value in caps.round(3))
            ax.annotate(label, (pose[0], pose[1] + 0.07), ha="center", fontsize=6, zorder=5)
        ax.set_xlim(x0 - 0.05, x1 + 0.05)
        ax.set_ylim(y1 + 0.05, y0 - 0.05)  # MARBLER's "up" is -y: draw y downwards like the Robotarium view
        return legend + f"; robot label = index: {', '.join(self.capability_names)}"

    def _draw_task(self, ax, state) -> str:
        return ""

    @classmethod
    def builtin_team_file(cls, split: str, num_agents: int | None = None):
        """The packaged table of ``split`` for a team size, as registered for the task (``register_task(teams=)``)."""
        from cashmarl.tasks.registry import task_entry

        num_agents = cls.default_num_agents if num_agents is None else int(num_agents)
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r} for {cls.name}; allowed: {', '.join(SPLITS)}")
        resource = task_entry(cls.name).teams.get(num_agents, {}).get(split)
        if resource is None:
            raise ValueError(f"no built-in {cls.name} {split!r} teams for num_agents={num_agents}; "
                             "pass your own team file for other sizes")
        return resource

    @classmethod
    def resolve_teams(cls, spec, num_agents: int | None = None):
        """A split name (``train``, ``test``, ``deployment``), a file, a mapping, a CapabilitySets or a TeamSet.

        A file or mapping with ``classes`` is a capability-sets file (:mod:`cashmarl.tasks.capability_sets`);
        any other is a team file (:mod:`cashmarl.tasks.teams`).
        """
        if isinstance(spec, str) and spec in SPLITS:
            resource = cls.builtin_team_file(spec, num_agents)
            with importlib.resources.as_file(resource) as path:
                teams = cls.resolve_teams(str(path))
        elif isinstance(spec, (CapabilitySets,)) or (hasattr(spec, "sample") and hasattr(spec, "team_size")):
            teams = spec
        else:
            data = spec if isinstance(spec, Mapping) else read_team_file(spec)
            from cashmarl.tasks.teams import team_file_name

            source = "team data" if isinstance(spec, Mapping) else team_file_name(spec)
            if isinstance(data, Mapping) and "classes" in data:
                teams = capability_sets_from_mapping(data, task=cls.name, capability_names=cls.capability_names,
                                                     source=source)
            else:
                from cashmarl.tasks.teams import load_teams

                teams = load_teams(spec, task=cls.name)
        if num_agents is not None and teams.team_size != num_agents:
            raise ValueError(f"{getattr(teams, 'source', 'teams')}: team_size {teams.team_size} does not match "
                             f"num_agents={num_agents}")
        return teams
