"""The task contract shared by every cashmarl environment (see docs/architecture.md).

Our tasks speak JaxMARL's ``MultiAgentEnv`` contract (dict observations/actions keyed by ``agent_i``, a
``"__all__"`` done, auto-reset in ``step``) without depending on ``jaxmarl``: robot capabilities live in the
env *state* so they can change during an episode, and reach a policy as named inputs, never by slicing an
observation vector.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from cashmarl.tasks import neighbours as _neighbours
from cashmarl.tasks.spaces import Box, Discrete


@struct.dataclass
class PolicyInputs:
    """What a policy needs per robot, with a leading agent axis ``[N, ...]`` (more leading axes under vmap).

    Attributes:
      observation: ``[N, D_task]`` task observation, without any capability entries.
      capabilities: ``[N, m]`` each robot's own capabilities, in the task's ``capability_names`` order.
      teammate_capabilities: ``[N, K, m]`` the capabilities of the K teammates robot i observes, in the order in
        which they appear in its observation (cyclic ``i+1, i+2, ...`` or nearest-first for k-NN observations).
    """

    observation: jnp.ndarray
    capabilities: jnp.ndarray
    teammate_capabilities: jnp.ndarray


# --------------------------------------------------------------------------------------------- the env base


class CapabilityEnv:
    """Base of every cashmarl task: JaxMARL's ``MultiAgentEnv`` contract plus capabilities in the state.

    A subclass sets the class attributes ``name`` and ``capability_names`` and implements
    ``_reset_task(key, capabilities) -> state``, ``_transition(key, state, actions[N]) -> (state, rewards[N],
    info)`` (which must advance ``state.step`` by one) and ``_task_observation(state, teammates) -> [N, D_task]``.
    Every state has fields ``agent_pos [N, 2]``, ``capabilities [N, m]`` and ``step`` (int32).

    Attributes:
      num_agents: ``N``; agents: ``["agent_0", …]`` in index order; num_capabilities: ``m``;
      num_teammates_observed: ``K`` (``N-1``, or ``k`` with the k-NN option); max_steps; num_actions (5).
      teams: the :class:`~cashmarl.tasks.teams.TeamSet` that :meth:`reset` draws from.
      degradable_capabilities: the capability names the paper's online changes (Failure, Battery Drain;
        :mod:`cashmarl.tasks.capability_changes`) weaken; ``()`` = none declared.
      battery_drain_rate: Battery Drain's per-step factor on them (None = none declared).

    A task may also define the classmethod ``feasible_teams(teamset) -> TeamSet``: the teams of a set that can succeed
    in every episode the task's default options draw for their size. It gives the ``train-feasible`` split
    (:func:`cashmarl.tasks.teams.builtin_teams`); a task without it has no such split.
    """

    name: str = "capability_env"
    capability_names: tuple[str, ...] = ()
    degradable_capabilities: tuple[str, ...] = ()
    battery_drain_rate: float | None = None
    num_actions: int = 5

    def __init__(
        self,
        num_agents: int,
        teams,
        *,
        neighbours: int | None = None,
        max_steps: int = 50,
        reference_episode_end: bool = False,
        obs_with_capabilities: bool = False,
    ):
        if isinstance(num_agents, bool) or not isinstance(num_agents, (int, np.integer)) or num_agents < 2:
            raise ValueError(f"num_agents must be an integer >= 2, got {num_agents!r}")
        if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
            raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
        if neighbours is not None and (
            isinstance(neighbours, bool) or not isinstance(neighbours, (int, np.integer))
            or not 1 <= neighbours <= num_agents - 1
        ):
            raise ValueError(f"neighbours must be None or an integer in 1..{num_agents - 1}, got {neighbours!r}")
        self._check_teams(teams, int(num_agents))
        self.num_agents = int(num_agents)
        self.agents = [f"agent_{i}" for i in range(self.num_agents)]
        self.num_capabilities = len(self.capability_names)
        self.neighbours = None if neighbours is None else int(neighbours)
        self.num_teammates_observed = self.num_agents - 1 if neighbours is None else self.neighbours
        self.max_steps = int(max_steps)
        self.reference_episode_end = bool(reference_episode_end)
        self.obs_with_capabilities = bool(obs_with_capabilities)
        self.teams = teams
        self._cyclic = _neighbours.cyclic_teammates(self.num_agents)
        obs_dim = self.task_obs_dim
        if self.obs_with_capabilities:
            obs_dim += self.num_capabilities * (1 + self.num_teammates_observed)
        self.obs_dim = obs_dim
        self.observation_spaces = {a: Box(-jnp.inf, jnp.inf, (obs_dim,)) for a in self.agents}
        self.action_spaces = {a: Discrete(self.num_actions) for a in self.agents}

    # ---- to be provided by a task
    @property
    def task_obs_dim(self) -> int:
        raise NotImplementedError

    def _reset_task(self, key, capabilities):
        raise NotImplementedError

    def _transition(self, key, state, actions):
        raise NotImplementedError

    def _task_observation(self, state, teammates):
        raise NotImplementedError

    # ---- validation
    def _check_teams(self, teams, num_agents: int) -> None:
        for attribute in ("sample", "team_size", "capability_names"):
            if not hasattr(teams, attribute):
                raise ValueError(f"teams must be a TeamSet (see cashmarl.tasks.teams), got {type(teams).__name__}")
        if tuple(teams.capability_names) != tuple(self.capability_names):
            raise ValueError(
                f"teams have capabilities {tuple(teams.capability_names)!r}; {self.name} needs "
                f"{tuple(self.capability_names)!r}"
            )
        if teams.team_size != num_agents:
            raise ValueError(f"teams have team_size {teams.team_size} but num_agents is {num_agents}")

    def _check_capabilities(self, capabilities) -> jax.Array:
        capabilities = jnp.asarray(capabilities, jnp.float32)
        chex.assert_shape(capabilities, (self.num_agents, self.num_capabilities))
        return capabilities

    # ---- JaxMARL MultiAgentEnv contract
    def reset(self, key):
        """A fresh episode with a team drawn from ``self.teams``: ``(obs, state)``."""
        key_team, key_task = jax.random.split(key)
        return self.reset_to_team(key_task, self.teams.sample(key_team))

    def reset_to_team(self, key, capabilities):
        """A fresh episode with the explicit team ``capabilities [N, m]`` (order = agent order)."""
        state = self._reset_task(key, self._check_capabilities(capabilities))
        return self.get_obs(state), state

    def step_env(self, key, state, actions):
        """One step without auto-reset: ``(obs, state, rewards, dones, info)``."""
        next_state, rewards, info, done = self._step_arrays(key, state, actions)
        return self.get_obs(next_state), next_state, self._agent_dict(rewards), self._dones(done), info

    def step(self, key, state, actions, reset_state=None):
        """One step; when the episode ends, the returned state/obs are a fresh episode's (JaxMARL semantics).

        ``rewards``, ``dones`` and ``info`` describe the transition that was taken, i.e. the terminal state
        before the reset. ``reset_state``, if given, replaces the freshly drawn episode (as in JaxMARL).
        """
        key_step, key_reset = jax.random.split(key)
        next_state, rewards, info, done = self._step_arrays(key_step, state, actions)
        if reset_state is None:
            # lax.cond draws the fresh episode only when one is needed (one env); under vmap the batched
            # predicate turns it into a select of both branches, i.e. JaxMARL's reset-every-step semantics.
            next_state = jax.lax.cond(done, lambda: self.reset(key_reset)[1], lambda: next_state)
        else:
            next_state = jax.tree.map(lambda fresh, cont: jnp.where(done, fresh, cont), reset_state, next_state)
        # One observation of the selected state (cheaper than selecting between two observations).
        return self.get_obs(next_state), next_state, self._agent_dict(rewards), self._dones(done), info

    def _step_arrays(self, key, state, actions):
        action_array = self._action_array(actions)
        next_state, rewards, info = self._transition(key, state, action_array)
        # Default: `done` on the max_steps-th step (ref. 8). The reference evaluated the step counter
        # before incrementing it, ending episodes one step late (51 steps): `reference_episode_end=True`.
        done = (state.step if self.reference_episode_end else next_state.step) >= self.max_steps
        return next_state, rewards, info, done

    def _action_array(self, actions) -> jax.Array:
        if isinstance(actions, dict):
            missing = [a for a in self.agents if a not in actions]
            if missing:
                raise ValueError(f"actions lack agent {missing[0]!r}; expected keys {self.agents}")
            actions = jnp.stack([jnp.asarray(actions[a]).reshape(()) for a in self.agents])
        actions = jnp.asarray(actions)
        chex.assert_shape(actions, (self.num_agents,))
        return actions.astype(jnp.int32)

    def _agent_dict(self, values) -> dict:
        return {a: values[i] for i, a in enumerate(self.agents)}

    def _dones(self, done) -> dict:
        dones = {a: done for a in self.agents}
        dones["__all__"] = done
        return dones

    def observation_space(self, agent: str) -> Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> Discrete:
        return self.action_spaces[agent]

    def get_avail_actions(self, state) -> dict:
        """Every action is always available (MPE)."""
        del state
        return {a: jnp.ones((self.num_actions,), jnp.int32) for a in self.agents}

    @property
    def agent_classes(self) -> dict:
        return {"agents": self.agents}

    # ---- observations and policy inputs
    def teammate_indices(self, state) -> jax.Array:
        """``[N, K]`` which robots each robot observes, in observation order (cyclic, or nearest first)."""
        if self.neighbours is None:
            return jnp.asarray(self._cyclic)
        return _neighbours.nearest_neighbours(state.agent_pos, self.neighbours)

    def observation_array(self, state) -> jax.Array:
        """``[N, D]`` the observations as one array (task obs, plus capabilities if ``obs_with_capabilities``)."""
        teammates = self.teammate_indices(state)
        observation = self._task_observation(state, teammates)
        if self.obs_with_capabilities:
            # The reference layout (capabilities last), in capability_names order; for JaxMARL consumers.
            teammate_caps = state.capabilities[teammates].reshape(self.num_agents, -1)
            observation = jnp.concatenate([observation, state.capabilities, teammate_caps], axis=-1)
        return observation

    def get_obs(self, state) -> dict:
        """``{agent: obs [D]}``."""
        return self._agent_dict(self.observation_array(state))

    def policy_inputs(self, state) -> PolicyInputs:
        """Task observation, own capabilities and observed teammates' capabilities, with a leading agent axis."""
        teammates = self.teammate_indices(state)
        return PolicyInputs(
            observation=self._task_observation(state, teammates),
            capabilities=state.capabilities,
            teammate_capabilities=state.capabilities[teammates],
        )

    def global_state(self, state) -> jax.Array:
        """``[S]`` = concat over agents of ``[observation_i, capabilities_i, teammate_capabilities_i]``."""
        inputs = self.policy_inputs(state)
        per_agent = jnp.concatenate(
            [inputs.observation, inputs.capabilities, inputs.teammate_capabilities.reshape(self.num_agents, -1)],
            axis=-1,
        )
        return per_agent.reshape(-1)

    @property
    def global_state_dim(self) -> int:
        return self.num_agents * (self.task_obs_dim + self.num_capabilities * (1 + self.num_teammates_observed))

    def _teammate_offsets(self, state, teammates) -> jax.Array:
        """``[N, 2K]`` observed teammates' positions relative to the robot, in observation order."""
        offsets = state.agent_pos[teammates] - state.agent_pos[:, None, :]
        return offsets.reshape(self.num_agents, -1)
