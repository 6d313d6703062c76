"""TD(λ) targets against a plain Python loop (CleanRL habit: equivalence tests for tricky kernels)."""

import jax
import numpy as np
import pytest

from cashmarl.algorithms.targets import td_lambda_returns


def python_td_lambda(rewards, next_values, dones, gamma, lam):
    """The λ-return by its forward-view definition, one trajectory at a time (no recursion tricks).

    G^λ_t = (1-λ) Σ_{n≥1} λ^{n-1} G^{(n)}_t, truncated at the window end (remaining weight on the longest return)
    and at episode ends (an episode's n-step returns stop growing after its last transition).
    """
    rewards, next_values, dones = map(np.asarray, (rewards, next_values, dones))
    T = len(rewards)
    out = np.zeros(T)
    for t in range(T):
        def n_step(n):
            # n-step return from t: rewards up to t+n-1 (or the episode end), then bootstrap unless it ended
            g, discount = 0.0, 1.0
            for k in range(t, t + n):
                g += discount * rewards[k]
                if dones[k]:
                    return g
                discount *= gamma
            return g + discount * next_values[t + n - 1]

        horizon = T - t  # longest return available in the window
        total, weight_left = 0.0, 1.0
        for n in range(1, horizon):
            w = (1 - lam) * lam ** (n - 1)
            total += w * n_step(n)
            weight_left -= w
        out[t] = total + weight_left * n_step(horizon)
    return out


@pytest.mark.parametrize("lam", [0.0, 0.6, 1.0])
def test_td_lambda_matches_python_loop_with_terminals(lam):
    rng = np.random.default_rng(0)
    T, B = 12, 5
    rewards = rng.normal(size=(T, B)).astype(np.float32)
    next_values = rng.normal(size=(T, B)).astype(np.float32)
    dones = rng.random((T, B)) < 0.2
    dones[-1, 0] = True  # a column that ends exactly at the window end (QMIX's full episodes)
    got = np.asarray(td_lambda_returns(rewards, next_values, dones, 0.9, lam))
    expected = np.stack(
        [python_td_lambda(rewards[:, b], next_values[:, b], dones[:, b], 0.9, lam) for b in range(B)], axis=1
    )
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-5)


def test_full_episode_uses_every_reward_and_bootstraps_zero_at_the_end():
    # QMIX's case: a 50-step episode that ends with its last transition; the last reward must count and the
    # (meaningless) next value after the end must not.
    T = 50
    rewards = np.zeros(T, np.float32)
    rewards[-1] = 1.0
    next_values = np.full(T, 100.0, np.float32)
    dones = np.zeros(T, bool)
    dones[-1] = True
    returns = np.asarray(td_lambda_returns(rewards, next_values, dones, 0.9, 0.6))
    assert returns[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(returns, python_td_lambda(rewards, next_values, dones, 0.9, 0.6), rtol=1e-5)


def test_td_lambda_is_jittable_and_checks_shapes():
    rewards = np.ones((4, 2), np.float32)
    jitted = jax.jit(td_lambda_returns, static_argnums=(3, 4))(rewards, rewards, rewards == 0, 0.9, 0.6)
    assert jitted.shape == (4, 2)
    with pytest.raises(ValueError, match="same shape"):
        td_lambda_returns(rewards, np.ones((4, 3)), rewards == 0, 0.9, 0.6)
