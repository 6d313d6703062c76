"""Which teammates a robot observes: all of them in cyclic order, or its k nearest neighbours.

Full observation (the reference's 3/4-robot tasks): robot ``i`` observes ``i+1, i+2, …, i+N-1 (mod N)``.

k-NN observation (the paper's 12-robot variants, "three nearest neighbours"): robot ``i`` observes the ``k``
robots closest to it, nearest first. Unlike the reference's ``argsort(d)[1:k+1]`` (ref. 19) a robot is never
its own neighbour, even when several robots share its position (all spawn at the origin); ties in distance go to
the lower index. Neighbours are re-chosen every step, so a slot's identity changes over time (ref. 20).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def cyclic_teammates(num_agents: int) -> np.ndarray:
    """``[N, N-1]`` int32: row ``i`` is ``i+1, i+2, …, i+N-1`` modulo ``N`` (the reference's roll order)."""
    agents = np.arange(num_agents)
    offsets = np.arange(1, num_agents)
    return ((agents[:, None] + offsets[None, :]) % num_agents).astype(np.int32)


def nearest_neighbours(positions: jax.Array, k: int) -> jax.Array:
    """Indices ``[N, k]`` of each robot's ``k`` nearest other robots, nearest first, ties to the lower index.

    Args:
      positions: ``[N, 2]`` robot positions.
      k: neighbours per robot, ``1 <= k <= N-1``.
    """
    num_agents = positions.shape[0]
    if not 1 <= k <= num_agents - 1:
        raise ValueError(f"k must be in 1..{num_agents - 1} for {num_agents} robots, got {k}")
    offsets = positions[None, :, :] - positions[:, None, :]
    squared_distance = jnp.sum(offsets * offsets, axis=-1)
    # Self-exclusion by +inf: a robot is never its own neighbour, even at distance 0 (ref. 19).
    squared_distance = jnp.where(jnp.eye(num_agents, dtype=bool), jnp.inf, squared_distance)
    # top_k returns the lower index first among equal values (XLA TopK is stable), which gives the
    # "ties to the lower index" rule; tests check it against a NumPy stable argsort.
    _, indices = jax.lax.top_k(-squared_distance, k)
    return indices.astype(jnp.int32)
