"""The shared optimiser builder: flattening must not change a single update."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from cashmarl.training import optim


def test_flattened_clipped_adamw_equals_the_leafwise_chain():
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    params = {"a": {"kernel": jax.random.normal(keys[0], (4, 3)), "bias": jnp.zeros(3)},
              "b": jax.random.normal(keys[1], (5,))}
    leafwise = optax.chain(optax.clip_by_global_norm(1.0), optax.adamw(1e-2, eps=1e-3, weight_decay=1e-2))
    flat = optim.clipped(optax.adamw(1e-2, eps=1e-3, weight_decay=1e-2), 1.0)
    state_leafwise, state_flat = leafwise.init(params), flat.init(params)
    p_leafwise = p_flat = params
    for step in range(3):  # gradient norms above the clip (x10) and below it (x0.01)
        scale = 10.0 if step < 2 else 0.01
        grads = jax.tree.map(lambda x, k=jax.random.fold_in(keys[2], step): scale * jax.random.normal(k, x.shape),
                             params)
        u_leafwise, state_leafwise = leafwise.update(grads, state_leafwise, p_leafwise)
        u_flat, state_flat = flat.update(grads, state_flat, p_flat)
        p_leafwise, p_flat = optax.apply_updates(p_leafwise, u_leafwise), optax.apply_updates(p_flat, u_flat)
        assert jax.tree.structure(u_flat) == jax.tree.structure(u_leafwise)
        for a, b in zip(jax.tree.leaves(p_flat), jax.tree.leaves(p_leafwise)):
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)
    assert not np.allclose(p_flat["b"], params["b"])


def test_non_positive_clip_is_rejected():
    with pytest.raises(ValueError, match="max_grad_norm=0 must be > 0"):
        optim.clipped(optax.adam(1e-3), 0)
