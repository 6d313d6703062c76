"""Return targets shared by the value-based and actor-critic algorithms.

All kernels are pure ``lax.scan`` functions over a leading time axis ``[T, ...]``; any trailing batch axes broadcast.
MAPPO's GAE lives here too (added by the MAPPO module), so every algorithm takes its targets from one place and one
set of equivalence tests (``tests/test_targets.py``).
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
    starts from ``G_{T−2} = r_{T−2} + γ V_{T−1}`` (known_bugs.md #35); see docs/deviations_parts/qmix.md.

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
