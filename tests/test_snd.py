"""SND kernels against straight NumPy loops, and the metric's invariants.

Stand-in policies are tiny recurrent functions written once against an array namespace ``xp`` so the same maths runs
in the vectorised JAX kernels (through step/unroll functions with the AgentNetwork contract) and in the NumPy loops.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.evaluation import snd as snd_lib
from cashmarl.tasks.base import PolicyInputs

D, M, H, A = 4, 2, 5, 5  # observation dim, capabilities, hidden width, actions


# --------------------------------------------------------------------------------------------------------------
# Stand-in policies


def robot_step(xp, variant, p, h, o, c, tc):
    """One robot's recurrent step. Variants:

    * ``memory``: capabilities enter the recurrent state (RNN-EXP-like);
    * ``head``: the recurrent state ignores capabilities, the output uses them (CASH-like);
    * ``blind``: capabilities are not inputs at all (RNN-IMP-like).
    """
    caps = xp.concatenate([c, tc.reshape(-1)])
    pre = p["wo"] @ o + p["wh"] @ h
    if variant == "memory":
        pre = pre + p["wc"] @ caps
    h_new = xp.tanh(pre)
    out = p["head"] @ h_new
    if variant in ("memory", "head"):
        out = out + (p["hyper"] @ caps) * h_new[:A]
    return h_new, out


def robot_params(rng, k):
    return {
        "wo": rng.normal(size=(H, D)),
        "wh": 1.5 * rng.normal(size=(H, H)),  # strong recurrence: a wrong hidden state changes the answer
        "wc": rng.normal(size=(H, M * (k + 1))),
        "head": 2.0 * rng.normal(size=(A, H)),
        "hyper": 2.0 * rng.normal(size=(A, M * (k + 1))),
    }


def to_jax(tree):
    return jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), tree)


def make_step(variant, independent=False):
    """An AgentNetwork-style step: (params, carry [B, N, H], inputs [B, N, ...], resets [B]) -> (carry, out)."""
    one = functools.partial(robot_step, jnp, variant)
    over_robots = jax.vmap(one, in_axes=(0 if independent else None, 0, 0, 0, 0))
    over_batch = jax.vmap(over_robots, in_axes=(None, 0, 0, 0, 0))

    def step(params, carry, inputs, resets):
        carry = jnp.where(resets[:, None, None], 0.0, carry)
        return over_batch(params, carry, inputs.observation, inputs.capabilities, inputs.teammate_capabilities)

    return step


def make_unroll(step):
    def unroll(params, carry, inputs, resets):
        def body(c, x):
            return step(params, c, x[0], x[1])

        return jax.lax.scan(body, carry, (inputs, resets))

    return unroll


def random_rollout(rng, t, b, n, k, *, identical_capabilities=False):
    observation = rng.normal(size=(t, b, n, D))
    if identical_capabilities:
        capabilities = np.broadcast_to(rng.uniform(size=(1, 1, 1, M)), (t, b, n, M)).copy()
        mates = np.broadcast_to(capabilities[:, :, :1, None, :], (t, b, n, k, M)).copy()
    else:
        capabilities = rng.uniform(size=(t, b, n, M))
        mates = rng.uniform(size=(t, b, n, k, M))
    carries = rng.normal(size=(t, b, n, H))
    resets = rng.uniform(size=(t, b)) < 0.3
    return observation, capabilities, mates, carries, resets


def policy_inputs(observation, capabilities, mates):
    return PolicyInputs(
        observation=jnp.asarray(observation, jnp.float32),
        capabilities=jnp.asarray(capabilities, jnp.float32),
        teammate_capabilities=jnp.asarray(mates, jnp.float32),
    )


# Compiled once per (variant, kind, pairs) and reused across tests (compile time dominates).
@functools.lru_cache(maxsize=None)
def jitted_snd(variant, kind="q", pairs="upper"):
    return jax.jit(
        functools.partial(snd_lib.snd, make_step(variant), kind=kind, pairs=pairs),
        static_argnames=("temperature",),
    )


@functools.lru_cache(maxsize=None)
def jitted_snd_independent(variant, kind="q", pairs="upper"):
    unroll = make_unroll(make_step(variant, independent=True))
    return jax.jit(functools.partial(snd_lib.snd_independent, unroll, kind=kind, pairs=pairs))


# --------------------------------------------------------------------------------------------------------------
# Shared-parameter SND


@pytest.mark.parametrize(
    "variant, n, k, kind, pairs",
    [
        ("memory", 3, 2, "q", "upper"),
        ("head", 3, 2, "logits", "upper"),
        ("memory", 3, 2, "q", "all"),
        ("memory", 12, 3, "q", "upper"),  # 12 robots, k-NN teammate block (K=3 < N-1)
    ],
)
def test_snd_equals_numpy_loop(variant, n, k, kind, pairs):
    rng = np.random.default_rng(n + k)
    t, b = 3, 2
    obs, caps, mates, carries, resets = random_rollout(rng, t, b, n, k)
    params = robot_params(rng, k)
    value, matrix = jitted_snd(variant, kind, pairs)(
        to_jax(params), jnp.asarray(carries, jnp.float32), policy_inputs(obs, caps, mates), jnp.asarray(resets)
    )
    policy = functools.partial(robot_step, np, variant, params)
    ref_value, ref_matrix, _ = snd_lib.snd_numpy(
        policy, carries, obs, caps, mates, resets, kind=kind, pairs=pairs
    )
    assert ref_value > 0.01  # the case is not trivially zero
    np.testing.assert_allclose(np.asarray(matrix), ref_matrix, atol=2e-5)
    np.testing.assert_allclose(float(value), ref_value, atol=2e-5)


def test_directed_distances_equal_loop_and_upper_triangle_is_their_mean():
    rng = np.random.default_rng(7)
    obs, caps, mates, carries, _ = random_rollout(rng, 2, 3, 4, 3)
    params = robot_params(rng, 3)
    directed = jax.jit(functools.partial(snd_lib.pairwise_distances, make_step("memory")))(
        to_jax(params), jnp.asarray(carries, jnp.float32), policy_inputs(obs, caps, mates)
    )
    policy = functools.partial(robot_step, np, "memory", params)
    _, _, ref_directed = snd_lib.snd_numpy(policy, carries, obs, caps, mates)
    np.testing.assert_allclose(np.asarray(directed), ref_directed, atol=2e-5)
    # The directed matrix is asymmetric (row i is measured on robot i's observations), hence the pairing rule.
    assert np.abs(ref_directed - ref_directed.T).max() > 1e-3
    value, _ = jax.jit(snd_lib.aggregate, static_argnums=1)(directed, "upper")
    upper = [ref_directed[i, j] for i in range(4) for j in range(i + 1, 4)]
    np.testing.assert_allclose(float(value), np.mean(upper), atol=2e-5)


def test_hidden_state_layout_matters_and_is_handled():
    """A policy that depends on its hidden state: the reference's [T, N*B] -> [N, T, B] scramble changes the answer."""
    rng = np.random.default_rng(3)
    t, b, n = 3, 2, 4
    obs, caps, mates, carries, _ = random_rollout(rng, t, b, n, 3)
    params = robot_params(rng, 3)
    run = jitted_snd("memory")
    value, _ = run(to_jax(params), jnp.asarray(carries, jnp.float32), policy_inputs(obs, caps, mates), None)
    policy = functools.partial(robot_step, np, "memory", params)
    ref_value, _, _ = snd_lib.snd_numpy(policy, carries, obs, caps, mates)
    np.testing.assert_allclose(float(value), ref_value, atol=2e-5)

    # known_bugs 47: agent-major [T, N*B, H] reshaped straight to [N, T, B, H].
    agent_major = np.transpose(carries, (0, 2, 1, 3)).reshape(t, n * b, H)
    scrambled = np.transpose(agent_major.reshape(n, t, b, H), (1, 2, 0, 3))
    scrambled_value, _ = run(to_jax(params), jnp.asarray(scrambled, jnp.float32), policy_inputs(obs, caps, mates), None)
    assert abs(float(scrambled_value) - ref_value) > 1e-3


def test_hidden_states_before_records_the_carry_used_at_each_step():
    rng = np.random.default_rng(11)
    t, b, n = 4, 2, 3
    obs, caps, mates, _, resets = random_rollout(rng, t, b, n, 2)
    resets[0] = True
    params = robot_params(rng, 2)
    step = make_step("memory")
    inputs = policy_inputs(obs, caps, mates)
    carries, outs = jax.jit(functools.partial(snd_lib.hidden_states_before, step))(
        to_jax(params), jnp.ones((b, n, H)), inputs, jnp.asarray(resets)
    )
    h = np.ones((b, n, H))
    for step_t in range(t):
        for env in range(b):
            if resets[step_t, env]:
                h[env] = 0.0
        np.testing.assert_allclose(np.asarray(carries[step_t]), h, atol=1e-5)
        for env in range(b):
            for robot in range(n):
                h_new, out = robot_step(
                    np, "memory", params, h[env, robot], obs[step_t, env, robot], caps[step_t, env, robot],
                    mates[step_t, env, robot],
                )
                np.testing.assert_allclose(np.asarray(outs[step_t, env, robot]), out, atol=1e-4)
                h[env, robot] = h_new


@pytest.mark.parametrize("variant", ["memory", "head"])
def test_snd_is_zero_for_identical_capabilities(variant):
    rng = np.random.default_rng(5)
    obs, caps, mates, carries, _ = random_rollout(rng, 3, 2, 3, 2, identical_capabilities=True)
    value, matrix = jitted_snd(variant)(
        to_jax(robot_params(rng, 2)), jnp.asarray(carries, jnp.float32), policy_inputs(obs, caps, mates), None
    )
    # Bitwise-equal inputs; XLA may still round batch lanes differently (~1e-9), hence the tolerance.
    assert abs(float(value)) < 1e-6
    assert np.abs(np.asarray(matrix)).max() < 1e-6


def test_snd_is_zero_for_a_policy_that_ignores_capabilities():
    """RNN-IMP: capabilities are not inputs, so SND = 0 by construction (known_bugs 53), up to batched rounding."""
    rng = np.random.default_rng(6)
    obs, caps, mates, carries, resets = random_rollout(rng, 3, 2, 3, 2)
    value, matrix = jitted_snd("blind")(
        to_jax(robot_params(rng, 2)), jnp.asarray(carries, jnp.float32), policy_inputs(obs, caps, mates),
        jnp.asarray(resets),
    )
    assert abs(float(value)) < 1e-6
    assert np.abs(np.asarray(matrix)).max() < 1e-6


def test_matrix_is_symmetric_bounded_with_zero_diagonal():
    rng = np.random.default_rng(8)
    obs, caps, mates, carries, _ = random_rollout(rng, 3, 2, 12, 3)
    params = robot_params(rng, 3)
    params["hyper"] *= 50.0  # near-deterministic, very different distributions: distances close to 1
    for pairs in ("upper", "all"):
        value, matrix = jitted_snd("memory", "q", pairs)(
            to_jax(params), jnp.asarray(carries, jnp.float32), policy_inputs(obs, caps, mates), None
        )
        matrix = np.asarray(matrix)
        if pairs == "upper":  # one number mirrored
            np.testing.assert_array_equal(matrix, matrix.T)
        else:  # (D + D^T) / 2: exact up to FMA contraction under jit (one float32 ulp)
            np.testing.assert_allclose(matrix, matrix.T, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(np.diag(matrix), 0.0)
        assert matrix.min() >= 0.0 and matrix.max() <= 1.0
        assert 0.5 < float(value) <= 1.0
        np.testing.assert_allclose(float(value), matrix[np.triu_indices(12, 1)].mean(), rtol=1e-6)


def hand_built_step(params, carry, inputs, resets):
    """Two actions, Q = [capability * observation, 0]: P(action 0) = sigmoid(c * o / temperature)."""
    q0 = inputs.capabilities[..., 0] * inputs.observation[..., 0]
    return carry, jnp.stack([q0, jnp.zeros_like(q0)], axis=-1)


@pytest.mark.parametrize("temperature", [1.0, 2.0])
def test_known_value_on_a_hand_built_two_robot_case(temperature):
    # Robot 0: capability 0, robot 1: capability ln 3. Robot 0's observations: 1 then 0; robot 1's: 1 and 1.
    capabilities = jnp.asarray([[[[0.0], [math.log(3.0)]]]] * 2)  # [T=2, B=1, N=2, m=1]
    observation = jnp.asarray([[[[1.0], [1.0]]], [[[0.0], [1.0]]]])
    inputs = PolicyInputs(observation, capabilities, jnp.zeros((2, 1, 2, 1, 1)))
    carries = jnp.zeros((2, 1, 2, 1))
    # With o = 1: P = [1/2, 1/2] vs [sigmoid(ln3 / T), .]: TVD = sigmoid(ln 3 / T) - 1/2; with o = 0: TVD = 0.
    at_one = 1.0 / (1.0 + 3.0 ** (-1.0 / temperature)) - 0.5
    if temperature == 1.0:
        assert at_one == pytest.approx(0.25)
    run = jax.jit(functools.partial(snd_lib.snd, hand_built_step, None), static_argnames=("pairs",))
    value, matrix = run(carries, inputs, temperature=temperature)
    np.testing.assert_allclose(float(value), at_one / 2, rtol=1e-6)  # robot 0's stream: o = 1, 0
    np.testing.assert_allclose(np.asarray(matrix), [[0.0, at_one / 2], [at_one / 2, 0.0]], rtol=1e-6)
    value_all, _ = run(carries, inputs, temperature=temperature, pairs="all")
    np.testing.assert_allclose(float(value_all), (at_one / 2 + at_one) / 2, rtol=1e-6)


# --------------------------------------------------------------------------------------------------------------
# INDV (per-robot networks)


def stacked_params(rng, n, k, identical=False):
    per_robot = [robot_params(rng, k)] * n if identical else [robot_params(rng, k) for _ in range(n)]
    return per_robot, jax.tree_util.tree_map(lambda *xs: jnp.asarray(np.stack(xs), jnp.float32), *per_robot)


@pytest.mark.parametrize("variant, n, k, kind", [("memory", 3, 2, "q"), ("head", 4, 3, "logits")])
def test_snd_independent_equals_numpy_loop(variant, n, k, kind):
    rng = np.random.default_rng(20 + n)
    t, b = 4, 2
    obs, caps, mates, _, resets = random_rollout(rng, t, b, n, k)
    resets[0] = True
    resets[2, 0] = True  # an episode boundary inside the window
    per_robot, params = stacked_params(rng, n, k)
    initial = rng.normal(size=(b, n, H))  # ignored after the reset at t = 0, as in a rollout
    value, matrix = jitted_snd_independent(variant, kind)(
        params, jnp.asarray(initial, jnp.float32), policy_inputs(obs, caps, mates), jnp.asarray(resets)
    )

    def network(index, h, o, c, tc):
        return robot_step(np, variant, per_robot[index], h, o, c, tc)

    ref_value, ref_matrix, _ = snd_lib.snd_independent_numpy(
        network, initial, obs, caps, mates, resets, kind=kind
    )
    assert ref_value > 0.01
    np.testing.assert_allclose(np.asarray(matrix), ref_matrix, atol=2e-5)
    np.testing.assert_allclose(float(value), ref_value, atol=2e-5)


def test_snd_independent_of_identical_networks_and_capabilities_is_zero():
    rng = np.random.default_rng(30)
    obs, caps, mates, _, _ = random_rollout(rng, 3, 2, 3, 2, identical_capabilities=True)
    _, params = stacked_params(rng, 3, 2, identical=True)
    value, _ = jitted_snd_independent("memory")(params, jnp.zeros((2, 3, H)), policy_inputs(obs, caps, mates), None)
    assert abs(float(value)) < 1e-6


def test_snd_independent_of_different_networks_is_positive_with_identical_capabilities():
    """Original SND: distinct networks differ even for identical robots (what INDV's diversity measures)."""
    rng = np.random.default_rng(31)
    obs, caps, mates, _, _ = random_rollout(rng, 3, 2, 3, 2, identical_capabilities=True)
    _, params = stacked_params(rng, 3, 2)
    value, _ = jitted_snd_independent("memory")(params, jnp.zeros((2, 3, H)), policy_inputs(obs, caps, mates), None)
    assert float(value) > 0.05


def test_snd_independent_of_copies_equals_shared_snd_when_memory_ignores_capabilities():
    """Identical copies of a CASH-like network (memory ignores capabilities): both definitions agree."""
    rng = np.random.default_rng(32)
    t, b, n = 4, 2, 3
    obs, caps, mates, _, resets = random_rollout(rng, t, b, n, 2)
    resets[0] = True
    per_robot, stacked = stacked_params(rng, n, 2, identical=True)
    inputs = policy_inputs(obs, caps, mates)
    independent, _ = jitted_snd_independent("head")(stacked, jnp.zeros((b, n, H)), inputs, jnp.asarray(resets))
    carries, _ = jax.jit(functools.partial(snd_lib.hidden_states_before, make_step("head")))(
        to_jax(per_robot[0]), jnp.zeros((b, n, H)), inputs, jnp.asarray(resets)
    )
    shared, _ = jitted_snd("head")(to_jax(per_robot[0]), carries, inputs, None)
    assert float(shared) > 0.01
    np.testing.assert_allclose(float(independent), float(shared), atol=2e-5)


# --------------------------------------------------------------------------------------------------------------
# Bad input: one-line ValueErrors


def small_inputs(n=3):
    rng = np.random.default_rng(0)
    obs, caps, mates, carries, _ = random_rollout(rng, 2, 1, n, max(n - 1, 1))
    return policy_inputs(obs, caps, mates), jnp.asarray(carries, jnp.float32)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"kind": "softmax"}, "kind='softmax'"),
        ({"pairs": "lower"}, "pairs='lower'"),
        ({"temperature": 0.0}, "temperature=0.0"),
        ({"kind": "logits", "temperature": 2.0}, "temperature=2.0"),
    ],
)
def test_bad_options_are_rejected(kwargs, message):
    inputs, carries = small_inputs()
    with pytest.raises(ValueError, match=message):
        snd_lib.snd(hand_built_step, None, carries, inputs, **kwargs)


def test_bad_shapes_are_rejected():
    inputs, carries = small_inputs()
    with pytest.raises(ValueError, match="carries_before"):
        snd_lib.snd(hand_built_step, None, carries[:, :, :2], inputs)
    with pytest.raises(ValueError, match="observation"):
        snd_lib.snd(hand_built_step, None, carries, inputs.replace(observation=inputs.observation[0]))
    with pytest.raises(ValueError, match="teammate_capabilities"):
        snd_lib.snd(
            hand_built_step, None, carries, inputs.replace(teammate_capabilities=inputs.teammate_capabilities[..., 0])
        )
    with pytest.raises(ValueError, match="resets"):
        snd_lib.snd(hand_built_step, None, carries, inputs, jnp.zeros((3,), bool))
    one_robot, one_carry = small_inputs(n=1)
    with pytest.raises(ValueError, match="N=1"):
        snd_lib.snd(hand_built_step, None, one_carry, one_robot)


def test_batched_sources_give_the_same_result():
    """source_batch_size bounds memory (lax.map over capability sources / streams) without changing the answer."""
    rng = np.random.default_rng(40)
    obs, caps, mates, carries, resets = random_rollout(rng, 2, 2, 5, 3)
    resets[0] = True
    inputs = policy_inputs(obs, caps, mates)
    params = to_jax(robot_params(rng, 3))
    step = make_step("memory")
    shared = jax.jit(snd_lib.pairwise_distances, static_argnums=0, static_argnames=("source_batch_size",))
    whole = shared(step, params, jnp.asarray(carries, jnp.float32), inputs)
    batched = shared(step, params, jnp.asarray(carries, jnp.float32), inputs, source_batch_size=2)
    np.testing.assert_allclose(np.asarray(batched), np.asarray(whole), atol=1e-6)

    _, stacked = stacked_params(rng, 5, 3)
    unroll = make_unroll(make_step("memory", independent=True))
    zeros, resets = jnp.zeros((2, 5, H)), jnp.asarray(resets)
    independent = jax.jit(
        snd_lib.independent_pairwise_distances, static_argnums=0, static_argnames=("source_batch_size",)
    )
    whole = independent(unroll, stacked, zeros, inputs, resets)
    batched = independent(unroll, stacked, zeros, inputs, resets, source_batch_size=3)
    np.testing.assert_allclose(np.asarray(batched), np.asarray(whole), atol=1e-6)
    with pytest.raises(ValueError, match="source_batch_size=0"):
        snd_lib.pairwise_distances(step, params, jnp.asarray(carries, jnp.float32), inputs, source_batch_size=0)
