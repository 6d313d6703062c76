"""SND in training-time evaluation (``run.eval_snd``): every algorithm's periodic evaluation can log the behavioural
diversity of its own episodes per team set, without changing any other number it reports, and the engine writes it
to ``metrics.csv`` (the SND learning curves of the paper's Figure ps-ablation)."""

from __future__ import annotations

import csv

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.training import config as config_lib
from cashmarl.training import engine, rollout
from cashmarl.training import snd as snd_lib

NETWORK = {"hidden_dim": 8, "hyper_hidden_dim": 4}
ALGORITHM = {
    "qmix": {"num_envs": 4, "buffer_size": 16, "batch_size": 4},
    "mappo": {"num_envs": 4, "num_minibatches": 2, "update_epochs": 2},
    "dagger": {"iterations": 2, "initial_trajectories": 8, "trajectories_per_iteration": 8, "num_envs": 8,
               "buffer_size": 32, "updates_per_iteration": 2, "batch_size": 4},
}
STEPS = {"dagger": 800}  # DAgger's budget must be whole iterations: 2 x 8 trajectories x 50 steps
EPISODES = 4


def _config(algo, architecture="cash", eval_snd=True, task=None, run=None):
    overrides = {
        "network": NETWORK,
        "algorithm": ALGORITHM[algo],
        "task": task or {},
        "run": {"eval_snd": eval_snd, "eval_episodes": EPISODES, "num_seeds": 1, "progress": False,
                "tensorboard": False, "checkpoint_interval": 0,
                **({"total_timesteps": STEPS[algo]} if algo in STEPS else {}), **(run or {})},
    }
    return config_lib.build_config(algo, "firefighting", architecture, overrides=overrides)


def _evaluation(algo, architecture="cash", eval_snd=True, task=None):
    algorithm = engine.build_algorithm(_config(algo, architecture, eval_snd, task))
    state = algorithm.init(jax.random.PRNGKey(3), seed=0)
    return jax.tree.map(np.asarray, jax.jit(algorithm.evaluate)(state, jax.random.PRNGKey(11)))


@pytest.mark.timeout(600)
@pytest.mark.parametrize("algo", ["qmix", "mappo", "dagger"])
def test_eval_snd_adds_snd_per_team_set_and_changes_nothing_else(algo):
    on, off = _evaluation(algo, eval_snd=True), _evaluation(algo, eval_snd=False)
    assert set(on) == set(off) | {"eval_id/snd", "eval_ood/snd"}
    for name, value in off.items():
        np.testing.assert_array_equal(on[name], value, err_msg=name)
    for name in ("eval_id/snd", "eval_ood/snd"):
        # CASH at initialisation already reads the capabilities: robots with different capabilities act differently
        assert on[name].shape == () and 0.0 < float(on[name]) <= 1.0, (name, on[name])


@pytest.mark.timeout(600)
def test_indv_uses_the_independent_snd():
    evaluation = _evaluation("qmix", "indv")
    assert all(0.0 < float(evaluation[f"{prefix}/snd"]) <= 1.0 for prefix in ("eval_id", "eval_ood"))


@pytest.mark.timeout(600)
def test_each_team_sets_snd_is_the_snd_of_its_own_episodes():
    """The evaluator rolls ID, OOD and validation episodes in one batch; each set's SND must come from its slice."""
    config = _config("qmix", task={"validation_teams": "validation"})
    algorithm = engine.build_algorithm(config)
    params = algorithm.init(jax.random.PRNGKey(3), seed=0).params["agent"]
    network = algorithm.agent_network
    train_env, test_env = algorithm.train_env, algorithm.test_env
    val_env = rollout.validation_env(config.task)
    key = jax.random.PRNGKey(5)
    out = jax.jit(rollout.config_evaluator(config, train_env, test_env, network))(params, key)
    assert {"eval_id/snd", "eval_ood/snd", "eval_val/snd"} <= set(out)

    def set_by_set(params, key):  # the same episodes, their SND computed set by set
        key_id, key_ood, key_rollout = jax.random.split(key, 3)
        team_keys = [(train_env, key_id), (test_env, key_ood), (val_env, jax.random.fold_in(key_ood, 1))]
        teams = [jax.vmap(env.teams.sample)(jax.random.split(k, EPISODES)) for env, k in team_keys]
        played = rollout.rollout_episodes(train_env, rollout.greedy_policy(network), params, key_rollout,
                                          3 * EPISODES, teams=jnp.concatenate(teams), keep_inputs=True)
        return [snd_lib.network_snd(network, params,
                                    jax.tree.map(lambda x: x[:, p * EPISODES:(p + 1) * EPISODES], played.inputs))[0]
                for p in range(3)]

    values = [float(v) for v in jax.jit(set_by_set)(params, key)]
    for prefix, expected in zip(("eval_id", "eval_ood", "eval_val"), values):
        np.testing.assert_allclose(float(out[f"{prefix}/snd"]), expected, rtol=1e-5, err_msg=prefix)
    assert len(set(values)) == 3  # three different team sets, three different diversities


@pytest.mark.timeout(600)
def test_engine_writes_the_snd_curve_and_rnn_imp_has_exactly_zero(tmp_path):
    """RNN-IMP has no capability input, so swapping capabilities changes nothing: SND is exactly 0 at every
    evaluation, through the engine and its metrics.csv."""
    config = _config("qmix", "rnn-imp", run={"total_timesteps": 400, "eval_interval": 200})
    engine.train_from_config(config, run_dir=tmp_path / "run")
    with open(tmp_path / "run" / "metrics.csv") as handle:
        rows = [row for row in csv.DictReader(handle) if row.get("eval_ood/success")]
    assert len(rows) >= 2
    assert all(float(row[f"{prefix}/snd"]) == 0.0 for row in rows for prefix in ("eval_id", "eval_ood"))
