"""Shared MPE physics of the Firefighting and Mining tasks (JaxMARL's ``SimpleMPE`` semantics, collisions off).

Per step and per robot, in this order (JaxMARL ``SimpleMPE._integrate_state``):

    position += velocity * DT          # the OLD velocity: an action moves the robot one step later
    velocity *= (1 - DAMPING)          # x 0.75
    velocity += force * DT             # mass 1; force = unit direction of the action * acceleration

So a constant push settles at ``0.4 * acceleration`` per axis (``force * DT / DAMPING``), i.e. ``0.04 *
acceleration`` distance per step. No walls, no collisions, no speed limit (the reference disables collisions and
keeps MPE's unbounded arena; ref. 9).

References:
  Lowe et al., "Multi-Agent Actor-Critic for Mixed Cooperative-Competitive Environments", NeurIPS 2017 (MPE).
  Rutherford et al., "JaxMARL: Multi-Agent RL Environments and Algorithms in JAX", 2024 (``SimpleMPE``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

DT = 0.1
DAMPING = 0.25
NUM_ACTIONS = 5

# Action index -> unit direction (JaxMARL's discrete MPE decoding): 0 no-op, 1 -x, 2 +x, 3 -y, 4 +y.
ACTION_DIRECTIONS = np.array([[0.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]], np.float32)


def action_forces(actions: jax.Array, acceleration: jax.Array) -> jax.Array:
    """Control forces ``[N, 2]`` of discrete actions ``[N]`` for robots with per-robot ``acceleration [N]``."""
    directions = jnp.asarray(ACTION_DIRECTIONS)[actions]
    return directions * acceleration[:, None]


def integrate(position: jax.Array, velocity: jax.Array, force: jax.Array) -> tuple[jax.Array, jax.Array]:
    """One semi-implicit MPE step ``(position, velocity) -> (position', velocity')``, all ``[N, 2]``.

    The arithmetic is written in the same order as JaxMARL's so both give the same floats.
    """
    new_position = position + velocity * DT
    new_velocity = velocity * (1 - DAMPING) + force * DT
    return new_position, new_velocity


def terminal_speed(acceleration) -> float:
    """Per-axis speed a robot settles at under a constant push: ``acceleration * DT / DAMPING`` (= 0.4 * accel)."""
    return acceleration * DT / DAMPING


def greedy_direction_actions(position: jax.Array, target: jax.Array) -> jax.Array:
    """The action whose direction best aligns with ``target - position`` (``[N, 2]`` each -> ``[N]`` int32).

    The reference experts' rule (docs/tasks.md, experts): ``argmax_a <U[a], d>`` with ties to the lowest index (so -x
    before +x, x before y), and the no-op when ``d = 0``. Normalising ``d`` does not change the argmax, so we skip
    it (and avoid the reference's 0/0 = NaN at the target, which also resolved to the no-op).
    """
    scores = (target - position) @ jnp.asarray(ACTION_DIRECTIONS).T
    return jnp.argmax(scores, axis=-1).astype(jnp.int32)
