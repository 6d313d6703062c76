"""Return targets shared by the value-based and actor-critic algorithms.

All kernels are pure ``lax.scan`` functions over a leading time axis ``[T, ...]``; any trailing batch axes broadcast.
QMIX takes its TD(λ) targets and MAPPO its GAE advantages from here: one place for return targets, each checked
against a plain Python loop (``tests/test_targets.py``, ``tests/test_gae.py``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def td_lambda_returns(rewards, next_values, dones, gamma: float, lam: float):
    """TD(λ) returns ``G_t`` for a trajectory, computed backwards in time.

    ``G_t = r_t + γ (1 − d_t) [(1 − λ) V_{t+1} + λ G_{t+1}]``, and past the last step of the window
    ``G_T := V_T`` (so a window cut before the episode ends bootstraps from its last next-state value).

    Every reward is used, and a transition whose ``dones[t]`` is true bootstraps **zero**: the episode ends there.
    The reference (JaxMARL ``qmix.py``, pymarl2 style) instead drops the last reward of each 50-step episode and
    starts from ``G_{T−2} = r_{T−2} + γ V_{T−1}`` (ref. 35); see docs/deviations.md (qmix).

    Args:
      rewards: ``[T, ...]`` reward of transition ``t`` (received after acting in ``s_t``).
      next_values: ``[T, ...]`` bootstrap value of the *next* state, ``V(s_{t+1})`` (for QMIX: the target mixer's
        ``Q_tot`` at the double-Q greedy actions).
      dones: ``[T, ...]`` true where the episode ended with transition ``t`` (no bootstrap across it).
      gamma: discount factor γ.
      lam: trace parameter λ (λ = 0 gives one-step TD, λ = 1 the Monte-Carlo return).

    Returns:
      ``[T, ...]`` the λ-returns, same dtype as ``rewards``.

    References:
      Sutton & Barto, *Reinforcement Learning: An Introduction* (2nd ed.), §12.1 (λ-return, recursive form).
    """
    rewards = jnp.asarray(rewards)
    next_values = jnp.asarray(next_values, dtype=rewards.dtype)
    continues = 1.0 - jnp.asarray(dones, dtype=rewards.dtype)
    if rewards.shape != next_values.shape or rewards.shape != continues.shape:
        raise ValueError(
            f"td_lambda_returns: rewards {rewards.shape}, next_values {next_values.shape} and dones "
            f"{continues.shape} must have the same shape [T, ...]"
        )

    def backward(next_return, transition):
        reward, next_value, cont = transition
        g = reward + gamma * cont * ((1.0 - lam) * next_value + lam * next_return)
        return g, g

    _, returns = jax.lax.scan(
        backward, next_values[-1], (rewards, next_values, continues), reverse=True
    )
    return returns


def generalized_advantage_estimates(
    rewards: jnp.ndarray,
    values: jnp.ndarray,
    dones: jnp.ndarray,
    last_value: jnp.ndarray,
    gamma: float = 0.99,
    gae_lambda: float = 0.95,
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """GAE(γ, λ) advantages and value targets over a time-major window.

    Transition ``t`` holds ``V(s_t)`` of the state the action was taken in, the reward ``r_t`` and ``done_t`` (the
    episode ended with this step)::

        delta_t = r_t + γ (1 − done_t) V(s_{t+1}) − V(s_t)
        A_t     = delta_t + γ λ (1 − done_t) A_{t+1}
        G_t     = A_t + V(s_t)            (the value target)

    with ``V(s_T) = last_value`` for the window's last transition.

    References:
      Schulman et al., "High-Dimensional Continuous Control Using Generalized Advantage Estimation", ICLR 2016.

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
