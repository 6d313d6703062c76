"""Running statistics (value normalisation) against NumPy, and MAPPO's use of them."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.networks.normalisation import RunningMeanStd


def test_running_statistics_equal_numpy_over_uneven_batches():
    rng = np.random.default_rng(0)
    batches = [rng.normal(3.0, 5.0, size=size).astype(np.float32) for size in (1, 7, 50, 3, 400, 2)]
    stats = RunningMeanStd.create()
    update = jax.jit(RunningMeanStd.update)
    for i, batch in enumerate(batches):
        stats = update(stats, batch)
        seen = np.concatenate(batches[: i + 1]).astype(np.float64)
        np.testing.assert_allclose(float(stats.mean), seen.mean(), rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(float(stats.var), seen.var(), rtol=1e-4, atol=1e-5)
        assert float(stats.count) == seen.size


def test_multidimensional_batches_are_flattened():
    values = np.arange(24, dtype=np.float32).reshape(2, 3, 4)
    stats = RunningMeanStd.create().update(values)
    np.testing.assert_allclose(float(stats.mean), values.mean(), rtol=1e-6)
    np.testing.assert_allclose(float(stats.var), values.var(), rtol=1e-6)


def test_fresh_statistics_are_the_identity_and_normalise_is_invertible():
    x = jnp.asarray([-3.0, 0.0, 12.5])
    fresh = RunningMeanStd.create()
    np.testing.assert_allclose(fresh.normalise(x), x, rtol=1e-6)
    stats = fresh.update(jnp.asarray([10.0, 20.0, 30.0, 44.0]))
    normalised = stats.normalise(x)
    assert not np.allclose(normalised, x)
    np.testing.assert_allclose(stats.denormalise(normalised), x, rtol=1e-5, atol=1e-5)
    # standardising the data the stats were built from gives mean 0 and std 1
    data = jnp.asarray([10.0, 20.0, 30.0, 44.0])
    z = np.asarray(stats.normalise(data))
    np.testing.assert_allclose([z.mean(), z.std()], [0.0, 1.0], atol=1e-5)


def test_a_constant_stream_does_not_divide_by_zero():
    stats = RunningMeanStd.create().update(jnp.full((5,), 2.0))
    assert np.isfinite(np.asarray(stats.normalise(jnp.asarray([2.0, 3.0])))).all()


# ---------------------------------------------------------------------------------------------------------------
# MAPPO with value normalisation


@pytest.mark.timeout(600)
def test_mappo_value_normalisation_tracks_targets_and_is_checkpointed(tmp_path):
    from cashmarl.training import checkpoint, engine
    from cashmarl.training.config import build_config

    config = build_config("mappo", "mining", "cash", overrides={
        "network": {"hidden_dim": 8, "hyper_hidden_dim": 4},
        "algorithm": {"num_envs": 4, "num_minibatches": 2, "update_epochs": 1, "value_normalisation": True},
        "run": {"total_timesteps": 400, "progress": False, "tensorboard": False, "eval_episodes": 2},
    })
    algorithm = engine.build_algorithm(config)
    state = algorithm.init(jax.random.PRNGKey(3), seed=0)
    assert float(state.value_norm.count) == 0
    update = jax.jit(algorithm.update)
    state, metrics = update(state)
    # 4 envs x 50 steps x 4 robots targets were seen; the stats' mean is the logged mean target.
    assert float(state.value_norm.count) == 4 * 50 * 4
    np.testing.assert_allclose(float(state.value_norm.mean), float(metrics["target_mean"]), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(float(state.value_norm.std), float(metrics["target_std"]), rtol=1e-3, atol=1e-4)
    for name in ("explained_variance", "advantage_std", "value_loss"):
        assert np.isfinite(float(metrics[name])), name
    # The statistics travel with the training state through a checkpoint (so a resume continues them exactly).
    checkpointer = checkpoint.Checkpointer(tmp_path / "ckpt")
    checkpointer.save(1, state, {"config": {"x": 1}})
    restored, _ = checkpointer.restore(algorithm.init(jax.random.PRNGKey(4), seed=0), {"x": 1})
    checkpointer.close()
    np.testing.assert_array_equal(np.asarray(restored.value_norm.mean), np.asarray(state.value_norm.mean))
    np.testing.assert_array_equal(np.asarray(restored.value_norm.var), np.asarray(state.value_norm.var))


# ---------------------------------------------------------------------------------------------------------------
# Per-feature statistics and the agent network's input normalisation


def test_per_feature_statistics_equal_numpy_over_uneven_batches():
    rng = np.random.default_rng(1)
    scales = np.asarray([0.1, 1.0, 30.0], np.float32)
    batches = [(rng.normal(size=shape) * scales + [5.0, -2.0, 0.0]).astype(np.float32)
               for shape in ((1, 3), (7, 3), (2, 5, 3), (40, 3))]
    stats = RunningMeanStd.create((3,))
    for i, batch in enumerate(batches):
        stats = stats.update(batch)
        seen = np.concatenate([b.reshape(-1, 3) for b in batches[: i + 1]]).astype(np.float64)
        np.testing.assert_allclose(np.asarray(stats.mean), seen.mean(0), rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(np.asarray(stats.var), seen.var(0), rtol=1e-4, atol=1e-5)
        assert float(stats.count) == seen.shape[0]
    with pytest.raises(ValueError, match=r"sample shape \(3,\)"):
        stats.update(np.zeros((4, 2), np.float32))


def _tiny_network(normalise: bool, architecture="cash"):
    from cashmarl.networks.agents import AgentNetworkConfig, InputSpec, make_agent_network

    config = AgentNetworkConfig(architecture=architecture, hidden_dim=8, hyper_hidden_dim=4, head="logits",
                                generated_layer="hidden", input_normalisation=normalise)
    return make_agent_network(config, InputSpec(obs_dim=5, num_capabilities=2, num_teammates=2, num_agents=3,
                                                num_actions=4))


def _random_inputs(rng, lead, scale=3.0):
    from cashmarl.tasks.base import PolicyInputs

    return PolicyInputs(
        observation=jnp.asarray(rng.normal(1.0, scale, lead + (3, 5)), jnp.float32),
        capabilities=jnp.asarray(rng.uniform(0, 0.5, lead + (3, 2)), jnp.float32),
        teammate_capabilities=jnp.asarray(rng.uniform(0, 0.5, lead + (3, 2, 2)), jnp.float32),
    )


@pytest.mark.parametrize("architecture", ["cash", "rnn-exp", "indv"])
def test_input_normalisation_is_the_plain_network_on_standardised_inputs(architecture):
    """With statistics S, the normalising network on raw inputs = the same weights on ``clip((x − μ) / σ)``
    computed by hand in NumPy; fresh statistics are the identity; the statistics are not counted as parameters."""
    from cashmarl.networks.agents import INPUT_CLIP, INPUT_STATISTICS
    from cashmarl.networks.params import count_params

    rng = np.random.default_rng(2)
    plain, normalising = _tiny_network(False, architecture), _tiny_network(True, architecture)
    params = normalising.init(jax.random.PRNGKey(0))
    learnable = normalising.learnable(params)
    assert INPUT_STATISTICS not in learnable
    assert count_params(learnable) == count_params(plain.init(jax.random.PRNGKey(0)))
    inputs = _random_inputs(rng, (6,))
    carry, resets = normalising.initial_carry((6,)), jnp.zeros((6,), bool)
    # fresh statistics (mean 0, variance 1): the identity
    np.testing.assert_allclose(normalising.step(params, carry, inputs, resets)[1],
                               plain.step(learnable, carry, inputs, resets)[1], rtol=1e-6, atol=1e-6)
    history = _random_inputs(rng, (4, 6), scale=0.2)
    params = normalising.update_input_statistics(params, history)
    stats = normalising.input_statistics(params)
    full = np.concatenate([np.asarray(history.observation), np.asarray(history.capabilities),
                           np.asarray(history.teammate_capabilities).reshape(4, 6, 3, 4)], -1).reshape(-1, 11)
    np.testing.assert_allclose(np.asarray(stats.mean), full.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(stats.var), full.var(0), rtol=1e-4, atol=1e-6)
    z = np.clip((np.concatenate([np.asarray(inputs.observation), np.asarray(inputs.capabilities),
                                 np.asarray(inputs.teammate_capabilities).reshape(6, 3, 4)], -1) - full.mean(0))
                / np.sqrt(full.var(0) + 1e-8), -INPUT_CLIP, INPUT_CLIP)
    assert np.abs(z).max() == INPUT_CLIP  # the observation's scale 3 against 0.2: some features are clipped
    from cashmarl.tasks.base import PolicyInputs

    standardised = PolicyInputs(observation=jnp.asarray(z[..., :5]), capabilities=jnp.asarray(z[..., 5:7]),
                                teammate_capabilities=jnp.asarray(z[..., 7:].reshape(6, 3, 2, 2)))
    np.testing.assert_allclose(normalising.step(params, carry, inputs, resets)[1],
                               plain.step(learnable, carry, standardised, resets)[1], rtol=1e-4, atol=1e-5)
    # unroll (over time) agrees with step, and no gradient reaches the statistics
    sequence = _random_inputs(rng, (3, 6))
    _, out = normalising.unroll(params, carry, sequence, jnp.zeros((3, 6), bool))
    step_carry = carry
    for t in range(3):
        step_carry, step_out = normalising.step(params, step_carry, jax.tree.map(lambda x: x[t], sequence),
                                                resets)
        np.testing.assert_allclose(out[t], step_out, rtol=1e-5, atol=1e-5)
    grads = jax.grad(lambda p: normalising.unroll(p, carry, sequence, jnp.zeros((3, 6), bool))[1].sum())(params)
    for leaf in jax.tree.leaves(grads[INPUT_STATISTICS]):
        np.testing.assert_array_equal(np.asarray(leaf), 0.0)
    assert any(np.abs(np.asarray(leaf)).max() > 0 for leaf in jax.tree.leaves(normalising.learnable(grads)))


def test_a_network_without_input_normalisation_keeps_no_statistics():
    network = _tiny_network(False)
    with pytest.raises(ValueError, match="input_normalisation=False"):
        network.input_statistics(network.init(jax.random.PRNGKey(0)))


def test_a_normalising_network_needs_its_params_to_build_its_inputs():
    network = _tiny_network(True)
    inputs = _random_inputs(np.random.default_rng(3), (2,))
    with pytest.raises(ValueError, match="pass its params"):
        network.network_inputs(inputs)
    params = network.update_input_statistics(network.init(jax.random.PRNGKey(0)), _random_inputs(
        np.random.default_rng(4), (5, 2)))
    encoder, context = network.network_inputs(inputs, params)
    np.testing.assert_array_equal(encoder, context[..., :5])  # CASH's encoder sees the standardised observation
    assert not np.allclose(context, network.full_observation(inputs))


@pytest.mark.timeout(600)
def test_mappo_observation_normalisation_tracks_inputs_and_is_checkpointed(tmp_path):
    """MAPPO merges every robot-step of a rollout into the actor's input statistics after the epochs (so the epochs
    saw the statistics the rollout acted on) and the statistics travel through a checkpoint."""
    from cashmarl.training import checkpoint, engine
    from cashmarl.training.config import build_config

    config = build_config("mappo", "mining", "cash", overrides={
        "network": {"hidden_dim": 8, "hyper_hidden_dim": 4},
        "algorithm": {"num_envs": 4, "num_minibatches": 2, "update_epochs": 1, "observation_normalisation": True},
        "run": {"total_timesteps": 400, "progress": False, "tensorboard": False, "eval_episodes": 2},
    })
    algorithm = engine.build_algorithm(config)
    actor = algorithm.actor
    state = algorithm.init(jax.random.PRNGKey(3), seed=0)
    assert float(actor.input_statistics(state.actor_params).count) == 0
    update = jax.jit(algorithm.update)
    after_one, _ = update(state)
    # What the first rollout played: collect() from the same state draws the same episodes.
    _, transitions, _ = jax.jit(algorithm.collect)(state)
    full = np.asarray(actor.full_observation(transitions.inputs)).reshape(-1, actor.spec.full_obs_dim)
    stats = actor.input_statistics(after_one.actor_params)
    assert float(stats.count) == 4 * 50 * 4
    np.testing.assert_allclose(np.asarray(stats.mean), full.mean(0), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(np.asarray(stats.var), full.var(0), rtol=1e-3, atol=1e-5)
    after_two, metrics = update(after_one)
    assert float(actor.input_statistics(after_two.actor_params).count) == 2 * 4 * 50 * 4
    assert np.isfinite(float(metrics["actor_loss"]))
    checkpointer = checkpoint.Checkpointer(tmp_path / "ckpt")
    checkpointer.save(2, after_two, {"config": {"x": 1}})
    restored, _ = checkpointer.restore(algorithm.init(jax.random.PRNGKey(4), seed=0), {"x": 1})
    checkpointer.close()
    for got, want in zip(jax.tree.leaves(actor.input_statistics(restored.actor_params)),
                         jax.tree.leaves(actor.input_statistics(after_two.actor_params))):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))


def test_export_refuses_a_policy_with_input_statistics():
    from cashmarl.evaluation.export import network_description

    assert network_description(_tiny_network(False))["architecture"] == "cash"
    with pytest.raises(ValueError, match="observation_normalisation=false"):
        network_description(_tiny_network(True))
