"""Generalised advantage estimation (GAE) for on-policy algorithms (MAPPO).

Time-major convention (PureJaxRL): transition ``t`` holds the value ``V(s_t)`` of the state the action was taken in,
the reward ``r_t`` it earned and ``done_t`` = *the episode ended with this step*. Then

    delta_t = r_t + gamma * (1 - done_t) * V(s_{t+1}) - V(s_t)
    A_t     = delta_t + gamma * lambda * (1 - done_t) * A_{t+1}
    G_t     = A_t + V(s_t)                                   (the value target)

with ``V(s_T)`` = ``last_value`` (the critic's value of the state after the window) for the last transition. A done
transition neither bootstraps nor receives advantage from the next episode, so a window may hold several episodes.
Our episodes end on the time limit (step 50); like the reference we treat that end as terminal (no bootstrap).

References:
  Schulman et al., "High-Dimensional Continuous Control Using Generalized Advantage Estimation", ICLR 2016.
  Yu et al., "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games" (MAPPO), NeurIPS 2022.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def generalized_advantage_estimates(
    rewards: jnp.ndarray,
    values: jnp.ndarray,
    dones: jnp.ndarray,
    last_value: jnp.ndarray,
    gamma: float = 0.99,
    gae_lambda: float = 0.95,
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """GAE(γ, λ) advantages and value targets over a time-major window.

    Args:
      rewards: ``[T, ...]`` rewards (any trailing batch axes, e.g. ``[T, envs, agents]``).
      values: ``[T, ...]`` critic values ``V(s_t)``, same shape as ``rewards``.
      dones: ``[T, ...]`` whether the episode ended with step ``t`` (bool or 0/1), same shape as ``rewards``.
      last_value: ``[...]`` the value of the state after the last step (bootstrap; ignored where ``dones[-1]``).
      gamma: discount factor in ``[0, 1]``.
      gae_lambda: GAE λ in ``[0, 1]``.

    Returns:
      ``(advantages, value_targets)``, both shaped like ``rewards``.
    """
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma={gamma} is out of range; allowed: 0 <= gamma <= 1")
    if not 0.0 <= gae_lambda <= 1.0:
        raise ValueError(f"gae_lambda={gae_lambda} is out of range; allowed: 0 <= gae_lambda <= 1")
    rewards, values, dones, last_value = map(jnp.asarray, (rewards, values, dones, last_value))
    if not (rewards.shape == values.shape == dones.shape) or rewards.ndim == 0:
        raise ValueError(
            f"rewards {rewards.shape}, values {values.shape} and dones {dones.shape} must share one shape [T, ...]"
        )
    if last_value.shape != rewards.shape[1:]:
        raise ValueError(f"last_value has shape {last_value.shape}; expected {rewards.shape[1:]} (rewards without T)")

    not_done = 1.0 - dones.astype(rewards.dtype)
    next_values = jnp.concatenate([values[1:], last_value[None]], axis=0)
    deltas = rewards + gamma * not_done * next_values - values

    def backward(advantage_after, step):
        delta, continues = step
        advantage = delta + gamma * gae_lambda * continues * advantage_after
        return advantage, advantage

    _, advantages = jax.lax.scan(backward, jnp.zeros_like(last_value), (deltas, not_done), reverse=True)
    return advantages, advantages + values
