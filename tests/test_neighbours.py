"""k-nearest-neighbour observations against a NumPy brute force; the 12-robot observation layouts."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cashmarl
from cashmarl.tasks.neighbours import cyclic_teammates, nearest_neighbours


def brute_force(positions, k):
    """Each robot's k nearest others, nearest first, ties to the lower index (stable sort), never itself."""
    result = []
    for i, p in enumerate(positions):
        others = [(float(np.sum((q - p) ** 2)), j) for j, q in enumerate(positions) if j != i]
        result.append([j for _, j in sorted(others)[:k]])
    return np.array(result)


@pytest.fixture(scope="module")
def knn():
    return jax.jit(jax.vmap(lambda p: nearest_neighbours(p, 3)))


def test_matches_brute_force_with_duplicates(knn):
    rng = np.random.default_rng(0)
    positions = rng.normal(size=(20, 12, 2)).astype(np.float32)
    positions[:, 5] = positions[:, 2]  # exact ties
    positions[:, 7] = positions[:, 3]
    positions[:10] = np.round(positions[:10], 1)  # many more ties on a coarse grid
    got = np.asarray(knn(jnp.asarray(positions)))
    for b in range(20):
        np.testing.assert_array_equal(got[b], brute_force(positions[b], 3))
        assert not np.any(got[b] == np.arange(12)[:, None])


def test_tie_at_reset_excludes_self(knn):
    got = np.asarray(knn(jnp.zeros((1, 12, 2))))[0]
    for i in range(12):
        expected = [j for j in range(12) if j != i][:3]
        np.testing.assert_array_equal(got[i], expected)
    with pytest.raises(ValueError):
        nearest_neighbours(jnp.zeros((3, 2)), 3)


def test_cyclic_order():
    np.testing.assert_array_equal(cyclic_teammates(4), [[1, 2, 3], [2, 3, 0], [3, 0, 1], [0, 1, 2]])


@pytest.mark.parametrize("name,task_dim", [("mining", 20), ("firefighting", 16)])
def test_knn_observation_layout(name, task_dim):
    env = cashmarl.make(name, num_agents=12, neighbours=3)
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    rng = np.random.default_rng(1)
    positions = rng.normal(size=(12, 2)).astype(np.float32)
    positions[4] = positions[9]  # a tie
    state = state.replace(agent_pos=jnp.asarray(positions))
    inputs, global_state = jax.jit(lambda s: (env.policy_inputs(s), env.global_state(s)))(state)
    obs = np.asarray(inputs.observation)
    caps = np.asarray(state.capabilities)
    nearest = brute_force(positions, 3)
    assert obs.shape == (12, task_dim)
    assert inputs.capabilities.shape == (12, 2) and inputs.teammate_capabilities.shape == (12, 3, 2)
    for i in range(12):
        np.testing.assert_array_equal(obs[i, :2], positions[i])  # ego position, not the neighbour's
        np.testing.assert_allclose(obs[i, 2:8], (positions[nearest[i]] - positions[i]).ravel(), atol=1e-6)
        np.testing.assert_array_equal(inputs.teammate_capabilities[i], caps[nearest[i]])
    if name == "mining":
        # the 28-dim layout of known_bugs 18: task 20 + ego caps 2 + 3 neighbours' caps 6; landmarks rel. to ego
        np.testing.assert_allclose(obs[0, 10:16], (np.array([[-0.5, 0.5], [0.5, 0.5], [0, -0.5]]) - positions[0]).ravel(),
                                   atol=1e-6)
        assert task_dim + 2 + 6 == 28 and global_state.shape == (12 * 28,)
