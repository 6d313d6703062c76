"""Hand-coded expert policies (the DAgger teachers), pure JAX functions of the true env state.

Both experts re-plan every step and steer each robot with the reference's bang-bang rule
(:func:`cashmarl.tasks.mpe.greedy_direction_actions`). They read the true state, capabilities included, even
when the student is capability-unaware (ref. 46).

References:
  the reference code's experts (GT-STAR-Lab/CASH, ``baselines/imitation_learning/dagger.py``);
  docs/deviations.md, ref. 44-46.
"""

from __future__ import annotations

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np

from cashmarl.tasks import mpe
from cashmarl.tasks.firefighting import ACCELERATION, WATER_CAPACITY
from cashmarl.tasks.mining import LANDMARK_POS, SITE

_MAX_ASSIGNMENTS = 1 << 20
ASSIGNMENTS = ("all", "reference")
TIE_BREAKS = ("index", "arrival")
MINING_TIE_BREAKS = ("index", "capacity")


def set_partitions(items: list, num_blocks: int) -> list[list[list]]:
    """Every partition of ``items`` into exactly ``num_blocks`` non-empty blocks, in ``more_itertools``'s order.

    The order matters: the reference expert breaks score ties by the first partition. Recursion: the first item
    either forms a block of its own (partitions of the rest into ``num_blocks - 1``) or joins each block of a
    partition of the rest into ``num_blocks``, first block first.
    """
    if num_blocks == 1:
        return [[list(items)]]
    if len(items) == num_blocks:
        return [[[item] for item in items]]
    if len(items) < num_blocks:
        return []
    first, rest = items[0], items[1:]
    partitions = [[[first], *p] for p in set_partitions(rest, num_blocks - 1)]
    for p in set_partitions(rest, num_blocks):
        for i in range(len(p)):
            partitions.append(p[:i] + [[first] + p[i]] + p[i + 1:])
    return partitions


def first_best(score: jax.Array, *tie_breaks: jax.Array) -> jax.Array:
    """Index of the highest ``score``; a tie goes to the lowest value of each ``tie_breaks`` array (same shape) in
    turn, then to the lowest index. Both experts choose their plan with it."""
    chosen = score >= jnp.max(score)
    for key in tie_breaks:
        masked = jnp.where(chosen, key, jnp.inf)
        chosen = masked <= jnp.min(masked)
    return jnp.argmax(chosen)


@functools.lru_cache(maxsize=None)
def fire_assignments(num_agents: int, num_fires: int, assignment: str = "all") -> np.ndarray:
    """``[A, N]`` int32 candidate robot→fire assignments, in tie-breaking order.

    ``"reference"``: the reference's candidates — every set partition into ``L`` blocks with block ``g`` sent to
    fire ``g`` (3 of the 6 assignments for N=3, L=2; ref. 44). ``"all"``: those first (so wherever a
    reference candidate is optimal both experts act identically), then every other of the ``L^N`` assignments in
    lexicographic order.
    """
    if assignment not in ASSIGNMENTS:
        raise ValueError(f"assignment must be one of {ASSIGNMENTS}, got {assignment!r}")
    count = num_fires ** num_agents
    if count > _MAX_ASSIGNMENTS:
        raise ValueError(
            f"{num_fires}^{num_agents} = {count} robot→fire assignments is too many (limit {_MAX_ASSIGNMENTS})"
        )
    rows = []
    for partition in set_partitions(list(range(num_agents)), num_fires):
        row = [0] * num_agents
        for fire, block in enumerate(partition):
            for agent in block:
                row[agent] = fire
        rows.append(tuple(row))
    if assignment == "all":
        listed = set(rows)
        rows += [r for r in itertools.product(range(num_fires), repeat=num_agents) if r not in listed]
    return np.array(rows, np.int32).reshape(-1, num_agents)


def firefighting_expert(assignment: str = "all", tie_break: str = "arrival"):
    """The Firefighting expert: pick the robot→fire assignment that best covers every fire, go to its fire.

    ``score = sum_g min(0, S_g - R_g)`` with ``S_g`` the water capacity sent to fire ``g`` (>= threshold as in the
    reward). Several assignments often score alike (every fire covered); ``tie_break`` picks among them:

    * ``"arrival"`` (default): the one whose last robot reaches its fire first, then the least summed arrival,
      robot ``n``'s arrival taken as ``max(0, |p_n - f_a(n)| - R_a(n)) / acceleration_n`` (distance to the fire's
      edge over its acceleration capability). A function of positions, fires and capabilities only, so
      renumbering the robots renumbers the actions (docs/dagger.md, "The Firefighting expert's ties").
    * ``"index"``: the first in :func:`fire_assignments`' order, the reference's rule: robot 0's group goes to fire
      0 whatever the geometry, so on 55% of the feasible training teams' starts the labels change when the robots
      are renumbered, which a robot's observation does not show.

    Exact ties left after ``"arrival"`` go to the first in that order.

    Args:
      assignment: ``"all"`` (every assignment; default) or ``"reference"`` (set partitions only).
      tie_break: ``"arrival"`` (default) or ``"index"`` (the reference's).

    Returns:
      ``policy(key, state) -> {agent_i: int32 action}``, jit- and vmap-able.
    """
    if assignment not in ASSIGNMENTS:
        raise ValueError(f"assignment must be one of {ASSIGNMENTS}, got {assignment!r}")
    if tie_break not in TIE_BREAKS:
        raise ValueError(f"tie_break must be one of {TIE_BREAKS}, got {tie_break!r}")

    def policy(key, state):
        del key  # deterministic
        num_agents, num_fires = state.agent_pos.shape[0], state.fire_pos.shape[0]
        table = fire_assignments(num_agents, num_fires, assignment)
        sends = jnp.asarray(np.eye(num_fires, dtype=np.float32)[table])  # [A, N, L]
        strength = jnp.einsum("anl,n->al", sends, state.capabilities[:, WATER_CAPACITY])
        score = jnp.sum(jnp.where(strength >= state.fire_radius, 0.0, strength - state.fire_radius), axis=-1)
        if tie_break == "arrival":
            distance = jnp.linalg.norm(state.agent_pos[:, None, :] - state.fire_pos[None, :, :], axis=-1)  # [N, L]
            to_edge = jnp.maximum(distance - state.fire_radius[None, :], 0.0)
            arrival = jnp.einsum("anl,nl->an", sends, to_edge) / state.capabilities[None, :, ACCELERATION]
            best = first_best(score, jnp.max(arrival, axis=-1), jnp.sum(arrival, axis=-1))
        else:
            best = first_best(score)
        chosen = jnp.asarray(table)[best]
        actions = mpe.greedy_direction_actions(state.agent_pos, state.fire_pos[chosen])
        return {f"agent_{i}": actions[i] for i in range(num_agents)}

    return policy


def mining_expert(tie_break: str = "index"):
    """The Mining expert: split the team between materials to best cover the remaining quotas, then shuttle.

    Every split ``b in {0,1}^N`` (1 = lumber) scores ``min(sum_{b=1} lumber_cap, -quota_lumber) + min(sum_{b=0}
    concrete_cap, -quota_concrete)`` over all robots, loaded ones included. Several splits often score alike;
    ``tie_break`` picks among them:

    * ``"index"`` (default): the lowest split index, the reference's rule (all concrete once both quotas are met);
      about 6% of the states along expert episodes get labels that change when the robots are renumbered.
    * ``"capacity"``: the split that sends the most capacity in all (each robot rather to the material it carries
      more of), then the least summed distance of the empty robots to their deposits' target points, then the
      lowest index. A function of capabilities, payloads and positions, so renumbering the robots renumbers the
      actions. DAgger's learner fits the training teams better with it but generalises worse (docs/learning.md,
      D20, D28, D33), so it is not the default.

    An empty robot heads for its material's deposit, a loaded one for the site; the target point is half-way from
    the origin to the landmark (the reference's quirk; ref. 45).

    Returns:
      ``policy(key, state) -> {agent_i: int32 action}``, jit- and vmap-able.
    """
    if tie_break not in MINING_TIE_BREAKS:
        raise ValueError(f"tie_break must be one of {MINING_TIE_BREAKS}, got {tie_break!r}")
    targets = 0.5 * jnp.asarray(LANDMARK_POS)  # the half-way points (ref. 45)

    def policy(key, state):
        del key  # deterministic
        num_agents = state.agent_pos.shape[0]
        if num_agents > 20:
            raise ValueError(f"the Mining expert enumerates 2^N splits; N={num_agents} is too many (limit 20)")
        splits = jnp.asarray(_material_splits(num_agents))  # [2^N, N], 1 = lumber
        lumber = splits @ state.capabilities[:, 1]
        concrete = (1.0 - splits) @ state.capabilities[:, 0]
        score = jnp.minimum(lumber, -state.quota[1]) + jnp.minimum(concrete, -state.quota[0])
        empty_handed = jnp.all(state.payload == 0, axis=-1)
        if tie_break == "capacity":
            to_deposit = jnp.linalg.norm(state.agent_pos[:, None, :] - targets[None, :SITE, :], axis=-1)  # [N, 2]
            travel = ((splits * to_deposit[:, 1] + (1.0 - splits) * to_deposit[:, 0])
                      @ empty_handed.astype(jnp.float32))
            best = first_best(score, -(lumber + concrete), travel)
        else:
            best = first_best(score)
        material = splits[best].astype(jnp.int32)
        landmark = jnp.where(empty_handed, material, SITE)
        actions = mpe.greedy_direction_actions(state.agent_pos, targets[landmark])
        return {f"agent_{i}": actions[i] for i in range(num_agents)}

    return policy


@functools.lru_cache(maxsize=None)
def _material_splits(num_agents: int) -> np.ndarray:
    codes = np.arange(2 ** num_agents)[:, None]
    return ((codes >> np.arange(num_agents)[None, :]) & 1).astype(np.float32)


def rollout_success(env, policy, key, num_episodes: int, teams=None):
    """Mean terminal ``info`` over ``num_episodes`` full episodes of ``policy`` (a check/benchmark helper).

    Args:
      env: a cashmarl task; policy: ``policy(key, state) -> {agent: action}``; teams: optional ``[E, N, m]``
        explicit teams (one per episode) instead of ``env.reset``'s draw.

    Returns:
      ``(metrics, team_return)``: dict of per-episode terminal-info means, mean summed team return.
    """
    key_reset, key_run = jax.random.split(key)
    reset_keys = jax.random.split(key_reset, num_episodes)
    if teams is None:
        _, states = jax.vmap(env.reset)(reset_keys)
    else:
        _, states = jax.vmap(env.reset_to_team)(reset_keys, teams)

    def one_step(carry, step_key):
        states, team_return = carry
        keys = jax.random.split(step_key, num_episodes)
        actions = jax.vmap(policy)(keys, states)
        _, next_states, rewards, _, info = jax.vmap(env.step_env)(keys, states, actions)
        team_return = team_return + sum(rewards[a] for a in env.agents)
        return (next_states, team_return), info

    steps = env.max_steps + (1 if env.reference_episode_end else 0)
    (_, team_return), infos = jax.lax.scan(
        one_step, (states, jnp.zeros((num_episodes,))), jax.random.split(key_run, steps)
    )
    terminal = {k: jnp.mean(v[-1].astype(jnp.float32)) for k, v in infos.items()}
    return terminal, jnp.mean(team_return)
