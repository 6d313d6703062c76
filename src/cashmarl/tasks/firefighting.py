"""Firefighting (the reference's ``MPE_simple_fire``): robots with different water capacity and acceleration
cover fires whose strength exceeds any single robot's capacity.

References:
  Fu et al., CoRL 2025, Section "Experiments" (Firefighting) and Appendix "Training on Larger Teams".
  docs/tasks.md (the task), docs/deviations.md ref. 1-9, 22-23 (deviations from the reference code, see
  docs/deviations.md (tasks)).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from cashmarl.tasks import mpe
from cashmarl.tasks.base import CapabilityEnv

WATER_CAPACITY, ACCELERATION = 0, 1  # capability columns (the paper's table order)
_FIRE_RADIUS_BY_TEAM_SIZE = {12: (0.3, 0.4)}  # paper appendix "Training on Larger Teams"
_DEFAULT_FIRE_RADIUS = (0.2, 0.3)  # reference yaml `fire_rad_range`
_SUCCESS_THRESHOLDS = ("inclusive", "strict")


def _default_fire_radius_range(num_agents: int) -> tuple[float, float]:
    """Fire strengths ``U(low, high)`` for a team size when the option is not given."""
    return _FIRE_RADIUS_BY_TEAM_SIZE.get(num_agents, _DEFAULT_FIRE_RADIUS)


def _first_free_or_best(clearance):
    """Index of the first positive entry of ``clearance [T]``, else of its maximum (first one on ties).

    Written with plain min/max reductions: ``argmax`` lowers to a variadic (value, index) reduction, which XLA:CPU
    does not vectorise; under ``vmap`` over thousands of envs it cost more than the rest of the step.
    """
    index = jnp.arange(clearance.shape[0])
    sentinel = clearance.shape[0]
    first_free = jnp.min(jnp.where(clearance > 0, index, sentinel))
    first_best = jnp.min(jnp.where(clearance == jnp.max(clearance), index, sentinel))
    return jnp.where(first_free < sentinel, first_free, first_best)


FEASIBLE_DESCRIPTION = "the training teams that can cover every fire of any draw"


@struct.dataclass
class FirefightingState:
    """Firefighting state (one env; every field gets a leading axis under vmap).

    Attributes:
      agent_pos, agent_vel: ``[N, 2]`` robot positions and velocities.
      fire_pos: ``[L, 2]`` fire centres; fire_radius: ``[L]`` fire radius = fire strength (coverage needed).
      capabilities: ``[N, 2]`` ``(water_capacity, acceleration)`` per robot; read by physics and reward every step.
      step: int32 steps taken in this episode.
    """

    agent_pos: jax.Array
    agent_vel: jax.Array
    fire_pos: jax.Array
    fire_radius: jax.Array
    capabilities: jax.Array
    step: jax.Array


class Firefighting(CapabilityEnv):
    """Firefighting: ``N`` robots start at the depot (0, 0) and must cover ``L`` fires at once.

    A robot covers a fire while its centre is strictly inside the fire's circle. Fire ``k`` is extinguished when
    the summed water capacity of the robots covering it reaches its strength: ``coverage_k >= radius_k``.

    Capabilities (``capability_names``): ``water_capacity`` (contribution to a fire's coverage) and
    ``acceleration`` (action force; terminal speed ``0.4 * acceleration`` per axis).

    Observation ``obs[agent_i]`` (task part, float32, ``D = 2 + 2K + 2 + 2L + L``; 14 for N=3, L=2; 16 for the
    12-robot k-NN variant with K=3, L=2):

    ============  ============  ====  ================================================================
    offset        field         dims  content
    ============  ============  ====  ================================================================
    0             ego_pos       2     robot i's absolute position (x, y)
    2             teammate_pos  2K    each observed teammate's position minus robot i's, in teammate
                                      order: cyclic ``i+1, …, i+N-1`` (K = N-1), or the k nearest,
                                      nearest first (ties to the lower index; never itself)
    2+2K          ego_vel       2     robot i's velocity (x, y)
    4+2K          fire_pos      2L    each fire's centre minus robot i's position, fire 0 first
    4+2K+2L       fire_radius   L     each fire's radius (= strength, the coverage it needs)
    ============  ============  ====  ================================================================

    With ``obs_with_capabilities=True`` the observation also ends with the robot's own capabilities (2) and
    the observed teammates' capabilities (2K), in ``(water_capacity, acceleration)`` order (the reference put
    ``[accel, rad]``). :meth:`policy_inputs` gives the same blocks as named arrays instead.

    Reward (every robot, post-step state): ``G - pos_shaping_factor * min_k |p_i - f_k|`` with
    ``G = sum_k (fire_out_reward if coverage_k >= radius_k else uncovered_penalty_factor * (coverage_k -
    radius_k))``. Fires stay lit: a covered fire pays every step (ref. 5).

    ``info`` (every step): ``success`` (every fire covered now), ``fires_extinguished`` (fraction covered now).

    Args:
      teams: the TeamSet :meth:`reset` draws teams from (task ``"firefighting"``).
      num_agents: ``N``; defaults to ``teams.team_size``.
      num_fires: ``L`` (2; the 12-robot paper variant does not state it, we keep 2).
      neighbours: ``None`` (observe every teammate) or ``k`` (the k nearest; the paper's 12-robot variant uses 3).
      fire_radius_range: fire strengths ``U(low, high)``; default (0.3, 0.4) for 12 robots, else (0.2, 0.3).
      fire_out_reward, uncovered_penalty_factor, pos_shaping_factor: reward constants (0.5, 1, 0.01 as
        configured in the reference yaml).
      success_threshold: ``"inclusive"`` (``coverage >= radius``, the reward's threshold) or ``"strict"`` (``>``,
        the reference's metric).
      max_steps: episode length (50); reference_episode_end: end on step ``max_steps + 1`` like the reference.
      obs_with_capabilities: append capabilities to ``obs`` (reference layout) for JaxMARL consumers.
      placement_tries: rejection-sampling candidates per fire.
    """

    name = "firefighting"
    capability_names = ("water_capacity", "acceleration")
    # Failure / Battery Drain (cashmarl.tasks.capability_changes): the paper defines them for the Robotarium tasks
    # only; ours (docs/deviations.md): a failing or draining robot's pump and drive both weaken, 0.99 per step.
    degradable_capabilities = ("water_capacity", "acceleration")
    battery_drain_rate = 0.99

    @classmethod
    def team_is_feasible(cls, capabilities, num_fires: int = 2, fire_radius_range=None) -> bool:
        """Whether the team ``capabilities [N, m]`` covers every fire of every draw: some robot→fire assignment gives
        each of the ``num_fires`` fires a total water capacity of at least the top of ``fire_radius_range`` (default:
        the env's for N robots). With 2 fires of U(0.2, 0.3), capacities {0.3, 0.2, 0.1} can, {0.2, 0.2, 0.1} cannot.
        """
        from cashmarl.tasks.experts import fire_assignments  # experts imports this module

        water = np.asarray(capabilities, np.float64)[:, WATER_CAPACITY]
        if fire_radius_range is None:
            fire_radius_range = _default_fire_radius_range(water.shape[0])
        need = float(fire_radius_range[1]) - 1e-9  # table decimals: 0.2 + 0.1 covers 0.3
        assignments = fire_assignments(water.shape[0], num_fires)  # [L^N, N], every robot→fire assignment
        totals = np.stack([(assignments == fire) @ water for fire in range(num_fires)], axis=-1)  # [L^N, L]
        return bool(np.any(np.all(totals >= need, axis=-1)))

    @classmethod
    def feasible_teams(cls, teamset):
        """The teams of ``teamset`` that :meth:`team_is_feasible` admits (the ``train-feasible`` split).

        Feasibility only grows with any robot's water capacity, so when the pool's ``N`` weakest robots can cover
        every fire, every draw can and the pool is returned as it is (the 24-robot pool of the 12-robot task, whose
        ordered draws are too many to list). Otherwise :meth:`TeamSet.select` lists the ordered draws that pass.
        """
        if teamset.pool is not None:
            weakest = teamset.pool[np.argsort(teamset.pool[:, WATER_CAPACITY], kind="stable")[:teamset.team_size]]
            if cls.team_is_feasible(weakest):
                return dataclasses.replace(teamset, split="train-feasible",
                                           description=f"{FEASIBLE_DESCRIPTION} (every draw of the pool)")
        return teamset.select(cls.team_is_feasible, split="train-feasible", description=FEASIBLE_DESCRIPTION)

    def __init__(
        self,
        teams=None,
        num_agents: int | None = None,
        *,
        num_fires: int = 2,
        neighbours: int | None = None,
        fire_radius_range: tuple[float, float] | None = None,
        fire_out_reward: float = 0.5,
        uncovered_penalty_factor: float = 1.0,
        pos_shaping_factor: float = 0.01,
        success_threshold: str = "inclusive",
        max_steps: int = 50,
        reference_episode_end: bool = False,
        obs_with_capabilities: bool = False,
        placement_tries: int = 24,
    ):
        if teams is None:
            from cashmarl.tasks.teams import builtin_teams

            teams = builtin_teams(self.name, "train", num_agents)
        num_agents = teams.team_size if num_agents is None else num_agents
        if isinstance(num_fires, bool) or not isinstance(num_fires, int) or num_fires < 1:
            raise ValueError(f"num_fires must be a positive integer, got {num_fires!r}")
        if success_threshold not in _SUCCESS_THRESHOLDS:
            raise ValueError(f"success_threshold must be one of {_SUCCESS_THRESHOLDS}, got {success_threshold!r}")
        if fire_radius_range is None:
            fire_radius_range = _default_fire_radius_range(num_agents)
        low, high = (float(v) for v in fire_radius_range)
        if not 0 < low <= high:
            raise ValueError(f"fire_radius_range must satisfy 0 < low <= high, got {fire_radius_range!r}")
        if isinstance(placement_tries, bool) or not isinstance(placement_tries, int) or placement_tries < 1:
            raise ValueError(f"placement_tries must be a positive integer, got {placement_tries!r}")
        self.num_fires = num_fires
        self.fire_radius_range = (low, high)
        self.fire_out_reward = float(fire_out_reward)
        self.uncovered_penalty_factor = float(uncovered_penalty_factor)
        self.pos_shaping_factor = float(pos_shaping_factor)
        self.success_threshold = success_threshold
        self.placement_tries = placement_tries
        super().__init__(
            num_agents,
            teams,
            neighbours=neighbours,
            max_steps=max_steps,
            reference_episode_end=reference_episode_end,
            obs_with_capabilities=obs_with_capabilities,
        )

    @property
    def task_obs_dim(self) -> int:
        return 2 + 2 * self.num_teammates_observed + 2 + 3 * self.num_fires

    # ---- reset
    def _place_fires(self, key, fire_radius):
        """Non-overlapping fire centres in ``[-1, 1]^2``, by rejection sampling with a budget per fire.

        The reference shared 20 tries among all fires and left an unplaced fire at (-100, -100) (ref. 7).
        Here fire ``k`` takes the first of ``placement_tries`` uniform candidates that does not overlap the fires
        placed before it (an exact rejection sample). Only if all of them overlap (worst case ~1e-13 per episode
        for the 3-robot strengths, ~1e-7 for the 12-robot ones) does it try the four corners of the square, which
        always fit a second fire (corner distance >= sqrt(2) > any two strengths), and failing those the candidate
        with the largest clearance: every fire is always placed inside the square.

        Random bits dominate the cost of a step (auto-reset draws a fresh episode every step), so fire 0 takes
        one draw and every candidate takes one 32-bit word: two 16-bit coordinates on a grid of pitch 2/65535.
        """
        key_first, key_rest = jax.random.split(key)
        placed = [jax.random.uniform(key_first, (2,), minval=-1.0, maxval=1.0)]
        if self.num_fires == 1:
            return jnp.stack(placed)
        words = jax.random.bits(key_rest, (self.num_fires - 1, self.placement_tries), jnp.uint32)
        halves = jnp.stack([words >> 16, words & 0xFFFF], axis=-1).astype(jnp.float32)
        candidates = halves * (2.0 / 65535.0) - 1.0
        corners = jnp.asarray([[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]], jnp.float32)
        for k in range(1, self.num_fires):  # L is small and static
            options = jnp.concatenate([candidates[k - 1], corners])
            previous = jnp.stack(placed)
            distance = jnp.linalg.norm(options[:, None, :] - previous[None, :, :], axis=-1)
            clearance = jnp.min(distance - fire_radius[:k][None, :] - fire_radius[k], axis=-1)
            placed.append(options[_first_free_or_best(clearance)])
        return jnp.stack(placed)

    def _reset_task(self, key, capabilities):
        key_radius, key_position = jax.random.split(key)
        low, high = self.fire_radius_range
        fire_radius = jax.random.uniform(key_radius, (self.num_fires,), minval=low, maxval=high)
        return FirefightingState(
            agent_pos=jnp.zeros((self.num_agents, 2), jnp.float32),  # the fire depot
            agent_vel=jnp.zeros((self.num_agents, 2), jnp.float32),
            fire_pos=self._place_fires(key_position, fire_radius),
            fire_radius=fire_radius,
            capabilities=capabilities,
            step=jnp.zeros((), jnp.int32),
        )

    # ---- step
    def fire_distances(self, state) -> jax.Array:
        """``[N, L]`` distance from each robot to each fire centre."""
        return jnp.linalg.norm(state.agent_pos[:, None, :] - state.fire_pos[None, :, :], axis=-1)

    def fire_coverage(self, state) -> jax.Array:
        """``[L]`` summed water capacity of the robots strictly inside each fire."""
        inside = self.fire_distances(state) < state.fire_radius[None, :]
        return state.capabilities[:, WATER_CAPACITY] @ inside.astype(jnp.float32)

    def rewards(self, state) -> jax.Array:
        """``[N]`` per-robot reward of ``state`` (the post-step state); see the class docstring."""
        distance = self.fire_distances(state)
        inside = distance < state.fire_radius[None, :]
        coverage = state.capabilities[:, WATER_CAPACITY] @ inside.astype(jnp.float32)
        fire_terms = jnp.where(
            coverage >= state.fire_radius,
            self.fire_out_reward,
            self.uncovered_penalty_factor * (coverage - state.fire_radius),
        )
        shaping = -self.pos_shaping_factor * jnp.min(distance, axis=-1)
        return jnp.sum(fire_terms) + shaping

    def metrics(self, state) -> dict:
        """``success`` (bool) and ``fires_extinguished`` (float) of ``state``; the one metrics implementation."""
        coverage = self.fire_coverage(state)
        if self.success_threshold == "strict":  # the reference's metric, `coverage > radius` (ref. 4)
            extinguished = coverage > state.fire_radius
        else:
            extinguished = coverage >= state.fire_radius
        return {
            "success": jnp.all(extinguished),
            "fires_extinguished": jnp.mean(extinguished.astype(jnp.float32)),
        }

    def _transition(self, key, state, actions):
        del key  # deterministic dynamics
        force = mpe.action_forces(actions, state.capabilities[:, ACCELERATION])
        agent_pos, agent_vel = mpe.integrate(state.agent_pos, state.agent_vel, force)
        state = state.replace(agent_pos=agent_pos, agent_vel=agent_vel, step=state.step + 1)
        return state, self.rewards(state), self.metrics(state)

    # ---- observation
    def _task_observation(self, state, teammates):
        fire_offsets = (state.fire_pos[None, :, :] - state.agent_pos[:, None, :]).reshape(self.num_agents, -1)
        fire_radius = jnp.broadcast_to(state.fire_radius, (self.num_agents, self.num_fires))
        return jnp.concatenate(
            [state.agent_pos, self._teammate_offsets(state, teammates), state.agent_vel, fire_offsets, fire_radius],
            axis=-1,
        )
