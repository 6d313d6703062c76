"""GAE against a plain Python loop (CleanRL-style kernel equivalence test)."""

import numpy as np
import pytest

from cashmarl.algorithms.targets import generalized_advantage_estimates


def gae_python_loop(rewards, values, dones, last_value, gamma, lam):
    """The textbook backward recursion, one scalar at a time."""
    T = rewards.shape[0]
    flat_r = rewards.reshape(T, -1)
    flat_v = values.reshape(T, -1)
    flat_d = dones.reshape(T, -1).astype(np.float64)
    flat_last = last_value.reshape(-1)
    advantages = np.zeros_like(flat_r, dtype=np.float64)
    for b in range(flat_r.shape[1]):
        running = 0.0
        for t in reversed(range(T)):
            next_value = flat_last[b] if t == T - 1 else flat_v[t + 1, b]
            non_terminal = 1.0 - flat_d[t, b]
            delta = flat_r[t, b] + gamma * next_value * non_terminal - flat_v[t, b]
            running = delta + gamma * lam * non_terminal * running
            advantages[t, b] = running
    advantages = advantages.reshape(rewards.shape)
    return advantages, advantages + values


@pytest.mark.parametrize("gamma,lam", [(0.99, 0.95), (0.9, 0.0), (1.0, 1.0)])
def test_gae_matches_python_loop_with_dones(gamma, lam):
    rng = np.random.default_rng(0)
    T, envs, agents = 23, 3, 4
    rewards = rng.normal(size=(T, envs, agents)).astype(np.float32)
    values = rng.normal(size=(T, envs, agents)).astype(np.float32)
    dones = rng.random(size=(T, envs, agents)) < 0.15
    dones[-1, 0] = True  # a window that ends exactly on an episode end must not bootstrap
    last_value = rng.normal(size=(envs, agents)).astype(np.float32)

    advantages, targets = generalized_advantage_estimates(rewards, values, dones, last_value, gamma, lam)
    expected_adv, expected_targets = gae_python_loop(rewards, values, dones, last_value, gamma, lam)

    np.testing.assert_allclose(np.asarray(advantages), expected_adv, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(targets), expected_targets, rtol=1e-5, atol=1e-5)


def test_done_stops_credit_from_the_next_episode():
    # A huge reward right after an episode boundary must not leak into the earlier episode's advantages.
    T = 6
    rewards = np.zeros((T, 1), np.float32)
    rewards[3] = 100.0
    values = np.zeros((T, 1), np.float32)
    dones = np.zeros((T, 1), bool)
    dones[2] = True
    advantages, _ = generalized_advantage_estimates(rewards, values, dones, np.zeros((1,), np.float32), 0.99, 0.95)
    advantages = np.asarray(advantages)[:, 0]
    np.testing.assert_array_equal(advantages[:3], 0.0)
    assert advantages[3] == pytest.approx(100.0)


def test_gae_rejects_bad_shapes_and_parameters():
    x = np.zeros((5, 2), np.float32)
    with pytest.raises(ValueError, match="gae_lambda"):
        generalized_advantage_estimates(x, x, x, x[0], 0.99, 1.5)
    with pytest.raises(ValueError, match="gamma"):
        generalized_advantage_estimates(x, x, x, x[0], -0.1, 0.95)
    with pytest.raises(ValueError, match="share one shape"):
        generalized_advantage_estimates(x, x[:, :1], x, x[0], 0.99, 0.95)
    with pytest.raises(ValueError, match="last_value"):
        generalized_advantage_estimates(x, x, x, x, 0.99, 0.95)
