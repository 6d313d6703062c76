"""Running statistics (value normalisation) against NumPy, and MAPPO's use of them."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.training.normalisation import RunningMeanStd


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
