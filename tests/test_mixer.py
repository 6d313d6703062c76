"""The QMIX mixer: monotonicity, equivalence with a NumPy implementation, shapes and errors."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.networks import QMixer


@pytest.fixture(scope="module")
def mixer():
    # A large init scale, so that the test is not trivially satisfied by near-zero weights.
    module = QMixer(3, init_scale=1.0)
    params = module.init(jax.random.PRNGKey(0), jnp.zeros((1, 3)), jnp.zeros((1, 10)))
    return module, params, jax.jit(module.apply)


def test_q_tot_is_non_decreasing_in_every_agent_q(mixer):
    module, params, _ = mixer
    rng = np.random.default_rng(1)
    agent_qs = jnp.asarray(3.0 * rng.normal(size=(64, 3)), jnp.float32)
    states = jnp.asarray(rng.normal(size=(64, 10)), jnp.float32)
    grads = jax.jit(jax.vmap(jax.grad(lambda q, s: module.apply(params, q, s)), in_axes=(0, 0)))(agent_qs, states)
    assert grads.shape == (64, 3)
    assert np.all(np.asarray(grads) >= 0.0)
    assert np.mean(np.asarray(grads) > 0.0) > 0.9  # informative: the gradients are not just zero


def test_mixer_matches_numpy(mixer):
    module, params, apply = mixer
    agent_qs = np.random.default_rng(0).normal(size=(2, 4, 3)).astype(np.float32)
    states = np.random.default_rng(1).normal(size=(2, 4, 10)).astype(np.float32)
    q_tot = np.asarray(apply(params, jnp.asarray(agent_qs), jnp.asarray(states)))
    assert q_tot.shape == (2, 4)
    p = jax.tree.map(np.asarray, params["params"])
    dense = lambda name, x: x @ p[name]["kernel"] + p[name]["bias"]  # noqa: E731
    relu = lambda x: np.maximum(x, 0.0)  # noqa: E731
    for i in range(2):
        for j in range(4):
            s, q = states[i, j], agent_qs[i, j]
            w1 = np.abs(dense("w1_output", relu(dense("w1_hidden", s)))).reshape(3, 32)
            b1 = dense("b1", s)
            w2 = np.abs(dense("w2_output", relu(dense("w2_hidden", s))))
            b2 = dense("b2_output", relu(dense("b2_hidden", s)))[0]
            pre = q @ w1 + b1
            hidden = np.where(pre > 0, pre, np.expm1(pre))  # elu
            np.testing.assert_allclose(q_tot[i, j], hidden @ w2 + b2, rtol=1e-4, atol=1e-4)


def test_mixer_rejects_bad_shapes(mixer):
    module, params, _ = mixer
    with pytest.raises(ValueError, match="built for 3"):
        module.apply(params, jnp.zeros((2, 4)), jnp.zeros((2, 10)))
    with pytest.raises(ValueError, match="leading axes"):
        module.apply(params, jnp.zeros((2, 3)), jnp.zeros((5, 10)))


def test_reference_init_scale_gives_near_zero_q_tot(mixer):
    # Reference init scale 1e-5: the mixer starts as (almost) the zero function.
    module = QMixer(3)  # same shapes as the fixture, so no new compilation
    params = module.init(jax.random.PRNGKey(0), jnp.zeros((1, 3)), jnp.zeros((1, 10)))
    q_tot = mixer[2](params, 10.0 * jnp.ones((2, 3)), jnp.ones((2, 10)))
    assert q_tot.shape == (2,) and float(jnp.max(jnp.abs(q_tot))) < 1e-6
