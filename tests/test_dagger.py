"""DAgger: kernels (β schedule, mixing, FIFO buffer, losses) and tiny runs on the real tasks, experts and engine."""

import collections
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.algorithms import dagger
from cashmarl.tasks.base import PolicyInputs
from cashmarl.training import config as config_lib
from cashmarl.training import engine

# ---------------------------------------------------------------------------------------------------------------
# β schedule


@pytest.mark.parametrize("beta,iterations", [(1.0, 10), (0.6, 4)])
def test_linear_beta_starts_at_beta_and_decays_by_equal_steps(beta, iterations):
    config = dagger.DAggerConfig(beta=beta, iterations=iterations)
    values = np.array([float(dagger.beta_at(config, k)) for k in range(iterations)])
    assert values[0] == pytest.approx(beta)
    np.testing.assert_allclose(np.diff(values), -beta / iterations, rtol=1e-5)  # linear, not multiplicative
    assert values[-1] == pytest.approx(beta / iterations, rel=1e-5)  # still some expert steps in the last iteration
    traced = jax.jit(lambda k: dagger.beta_at(config, k))
    np.testing.assert_allclose([float(traced(jnp.int32(k))) for k in range(iterations)], values, rtol=1e-6)


def test_constant_beta_is_behaviour_cloning():
    config = dagger.DAggerConfig(beta_schedule="constant-1", beta=0.3)
    assert all(float(dagger.beta_at(config, k)) == 1.0 for k in range(12))


# ---------------------------------------------------------------------------------------------------------------
# Mixing


@pytest.mark.parametrize("beta", [0.0, 0.3, 0.75, 1.0])
def test_mixing_follows_the_expert_with_probability_beta_per_environment(beta):
    envs, agents = 20_000, 3
    expert = jnp.zeros((envs, agents), jnp.int32)
    learner = jnp.broadcast_to(jnp.arange(1, agents + 1, dtype=jnp.int32), (envs, agents))
    actions, learner_acted = dagger.mix_actions(jax.random.PRNGKey(3), beta, expert, learner)
    actions, learner_acted = np.asarray(actions), np.asarray(learner_acted)
    assert abs(learner_acted.mean() - (1.0 - beta)) < 0.015
    # all robots of an environment follow the same source (the reference's rule)
    np.testing.assert_array_equal(actions[learner_acted], np.asarray(learner)[learner_acted])
    np.testing.assert_array_equal(actions[~learner_acted], 0)


# ---------------------------------------------------------------------------------------------------------------
# Buffer


def _numbered_episodes(first: int, count: int, length: int = 3, agents: int = 2) -> dagger.LabelledTrajectory:
    """``count`` fake episodes whose every entry encodes (episode id, step) so a sample can be traced back."""
    ids = np.arange(first, first + count)[:, None, None]
    steps = np.arange(length)[None, :, None]
    code = np.broadcast_to(ids * 100 + steps, (count, length, agents)).astype(np.int32)
    inputs = PolicyInputs(
        observation=jnp.asarray(code[..., None], jnp.float32),
        capabilities=jnp.zeros((count, length, agents, 2)),
        teammate_capabilities=jnp.zeros((count, length, agents, 1, 2)),
    )
    return dagger.LabelledTrajectory(inputs, jnp.asarray(code), jnp.asarray(code), jnp.zeros((count, length), bool))


def test_buffer_aggregates_whole_episodes_and_evicts_the_oldest_first():
    capacity = 5
    buffer = dagger.make_buffer(capacity, capacity)
    state = buffer.init(jax.tree.map(lambda x: x[0], _numbered_episodes(0, 1)))
    sample_many = jax.jit(lambda state, keys: jax.vmap(lambda k: buffer.sample(state, k).experience)(keys))
    kept = collections.deque(maxlen=capacity)  # the plain-Python FIFO to compare with
    first = 0
    for count in (3, 1, 3, 2):
        state = buffer.add(state, _numbered_episodes(first, count))
        kept.extend(range(first, first + count))
        first += count
        sample = sample_many(state, jax.random.split(jax.random.PRNGKey(first), 50))  # 50 batches of 5
        sample = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), sample)
        code = np.asarray(sample.expert_actions)  # [250, T, N]
        episode_ids = code[:, 0, 0] // 100
        assert set(episode_ids.tolist()) == set(kept)  # uniform over what is kept: every kept episode shows up
        # items are whole episodes: every step and robot of a sample belongs to the same episode, in order
        expected = episode_ids[:, None, None] * 100 + np.arange(3)[None, :, None]
        np.testing.assert_array_equal(code, np.broadcast_to(expected, code.shape))
        np.testing.assert_array_equal(np.asarray(sample.inputs.observation)[..., 0], code)


# ---------------------------------------------------------------------------------------------------------------
# Losses


def test_cross_entropy_and_mse_match_hand_computed_values():
    outputs = np.array([[[2.0, 0.0, -1.0, 0.5, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0]]], np.float32)  # [1, 2, 5]
    labels = np.array([[0, 3]])
    # CE: -log softmax; row 2 is uniform -> log 5
    row1 = -(2.0 - np.log(np.exp(2.0) + 1.0 + np.exp(-1.0) + np.exp(0.5) + 1.0))
    expected_ce = (row1 + np.log(5.0)) / 2
    # MSE over states and actions: row 1 (2-1)^2 + 0 + 1 + 0.25 + 0 = 2.25; row 2 a single (0-1)^2 = 1
    expected_mse = (2.25 + 1.0) / 10
    assert float(dagger.imitation_loss(outputs, labels, "cross-entropy")) == pytest.approx(expected_ce, rel=1e-6)
    assert float(dagger.imitation_loss(outputs, labels, "mse")) == pytest.approx(expected_mse, rel=1e-6)


def test_losses_match_a_numpy_loop_on_random_outputs():
    rng = np.random.default_rng(0)
    outputs = rng.normal(size=(4, 6, 3, 5)).astype(np.float32) * 2
    labels = rng.integers(0, 5, size=(4, 6, 3))
    ce, mse = [], []
    for index in np.ndindex(labels.shape):
        logits, label = outputs[index].astype(np.float64), labels[index]
        ce.append(np.log(np.exp(logits).sum()) - logits[label])
        mse.extend((logits - np.eye(5)[label]) ** 2)
    assert float(dagger.imitation_loss(outputs, labels, "cross-entropy")) == pytest.approx(np.mean(ce), rel=1e-5)
    assert float(dagger.imitation_loss(outputs, labels, "mse")) == pytest.approx(np.mean(mse), rel=1e-5)
    with pytest.raises(ValueError, match="loss"):
        dagger.imitation_loss(outputs, labels, "hinge")


# ---------------------------------------------------------------------------------------------------------------
# Config, presets, counts


def test_bad_settings_give_one_line_errors():
    with pytest.raises(ValueError, match="beta_schedule"):
        dagger.check_config(dagger.DAggerConfig(beta_schedule="exponential"))
    with pytest.raises(ValueError, match="multiple of algorithm.num_envs"):
        dagger.check_config(dagger.DAggerConfig(trajectories_per_iteration=1001))
    with pytest.raises(ValueError, match="buffer_size"):
        dagger.check_config(dagger.DAggerConfig(counts_per_env=True, buffer_size=3000))  # 4 x 1000 > 3000
    with pytest.raises(ValueError, match="run.total_timesteps"):
        config_lib.build_config("dagger", "firefighting", "cash", overrides={"algorithm": {"iterations": 5}})
    with pytest.raises(ValueError, match="beta"):
        dagger.check_config(dagger.DAggerConfig(beta=1.5))
    # The expert's tie-break rule is checked against the task's expert, before anything is built.
    with pytest.raises(ValueError, match=r"algorithm.expert_tie_break='arrival' does not fit the mining expert: "
                                         r"tie_break must be one of \('index', 'capacity'\)"):
        config_lib.build_config("dagger", "mining", "cash", overrides={"algorithm": {"expert_tie_break": "arrival"}})
    with pytest.raises(ValueError, match="algorithm.expert_tie_break='index' does not fit the material_transport "
                                         "expert: unknown option 'tie_break'"):
        config_lib.build_config("dagger", "material_transport", "cash",
                                overrides={"algorithm": {"expert_tie_break": "index"}})


def test_paper_preset_counts_episodes_and_reference_counts_are_per_env():
    config = config_lib.build_config("dagger", "mining", "cash")
    assert config.network.hidden_dim == 2048 and config.network.hyper_hidden_dim == 1024
    assert config.algorithm.loss == "cross-entropy" and config.algorithm.beta_schedule == "linear"
    assert dagger.steps_per_iteration(config.algorithm) == 1000 * 50
    assert config.run.total_timesteps == 10 * 1000 * 50
    reference = dataclasses.replace(config.algorithm, counts_per_env=True, beta_schedule="constant-1", loss="mse")
    assert dagger.steps_per_iteration(reference) == 4 * 1000 * 50  # known_bugs #42: 4000 episodes per phase


@pytest.mark.parametrize("task", ["firefighting", "mining"])
def test_cpu_preset_keeps_the_paper_parameter_ratio(task):
    from cashmarl.networks import agent_param_count
    from cashmarl.networks.params import task_input_spec
    from cashmarl.training.config import agent_network_config

    def count(architecture, preset):
        overrides = preset(task, architecture)
        config = config_lib.build_config("dagger", task, architecture, overrides=overrides)
        return agent_param_count(agent_network_config(config), task_input_spec(task))

    paper_ratio = count("cash", dagger.paper_preset) / count("rnn-exp", dagger.paper_preset)
    cpu_ratio = count("cash", dagger.cpu_preset) / count("rnn-exp", dagger.cpu_preset)
    assert 0.39 < paper_ratio < 0.41
    assert abs(cpu_ratio - paper_ratio) < 0.06
    # Small enough for a CPU: CASH 128/64 vs RNN 256 on both tasks (Mining: 164,549 / 402,949, ratio 0.41;
    # Firefighting's observation is smaller), a hundredth of the paper's widths.
    assert 100_000 < count("cash", dagger.cpu_preset) < count("rnn-exp", dagger.cpu_preset) < 500_000
    assert count("rnn-exp", dagger.cpu_preset) < count("rnn-exp", dagger.paper_preset) / 100


# ---------------------------------------------------------------------------------------------------------------
# The real algorithm: a tiny DAgger on Firefighting, iterated the way the engine does (state in, state out)

TINY = dict(iterations=4, initial_trajectories=16, trajectories_per_iteration=16, num_envs=8, buffer_size=64,
            updates_per_iteration=5, batch_size=4, lr=3e-2)


def _tiny_config(task="firefighting", architecture="cash", seeds=1, iterations=4, **algorithm):
    algorithm = {**TINY, "iterations": iterations, **algorithm}
    steps = dagger.steps_per_iteration(dagger.DAggerConfig(**algorithm))
    overrides = {
        "algorithm": algorithm,
        "network": {"hidden_dim": 8, "hyper_hidden_dim": 8},
        "run": {"total_timesteps": iterations * steps, "eval_interval": steps, "checkpoint_interval": steps,
                "eval_episodes": 4, "num_seeds": seeds, "progress": False, "tensorboard": False},
    }
    return config_lib.build_config("dagger", task, architecture, overrides=overrides)


@pytest.mark.parametrize("decay", [False, True])
def test_learning_rate_is_constant_or_decays_linearly_to_zero_over_every_gradient_step(decay):
    """Adam's first steps on a constant gradient move each parameter by ~lr; with ``lr_linear_decay`` the step
    shrinks by lr / (iterations x updates_per_iteration) per gradient step and is 0 from the last one on."""
    algorithm = engine.build_algorithm(_tiny_config(iterations=2, updates_per_iteration=2, lr_linear_decay=decay))
    total = 2 * 2
    params = {"w": jnp.zeros(3)}
    state = algorithm.optimizer.init(params)
    grads = {"w": jnp.full(3, 0.1)}  # global norm 0.17 < max_grad_norm: not clipped
    steps = []
    for _ in range(total + 1):
        updates, state = algorithm.optimizer.update(grads, state, params)
        steps.append(float(-updates["w"][0]))
    lr = TINY["lr"]
    adam = 0.1 / (0.1 + algorithm.algo.adam_eps)  # m_hat / (sqrt(v_hat) + eps) for a constant gradient
    expected = [lr * (1 - k / total) * adam if decay else lr * adam for k in range(total + 1)]
    np.testing.assert_allclose(steps, expected, rtol=1e-5, atol=1e-9)


@pytest.fixture(scope="module")
def iterated():
    """A DAgger and the states after 0..3 iterations (one compiled ``update``, called with each new state)."""
    algorithm = engine.build_algorithm(_tiny_config())
    update = jax.jit(algorithm.update)
    states, metrics = [algorithm.init(jax.random.PRNGKey(7), 0)], []
    for _ in range(3):
        state, metric = update(states[-1])
        states.append(state)
        metrics.append(jax.device_get(metric))
    return algorithm, states, metrics


def _added_in(algorithm, state_after, iteration):
    """The episodes iteration ``iteration`` appended, read back from the FIFO buffer of the following state."""
    per_iteration = algorithm.episodes_per_iteration
    start = algorithm.algo.initial_trajectories + iteration * per_iteration
    index = np.arange(start, start + per_iteration) % algorithm.algo.buffer_size
    return jax.tree.map(lambda x: x[0, index], state_after.buffer.experience)


def _greedy(algorithm, params, trajectories):
    return np.asarray(jnp.argmax(dagger.learner_outputs(algorithm.agent_network, params, trajectories), -1))


@pytest.mark.timeout(300)
def test_initial_data_is_pure_expert(iterated):
    algorithm, states, _ = iterated
    initial = jax.tree.map(lambda x: x[0, : algorithm.algo.initial_trajectories], states[0].buffer.experience)
    assert int(states[0].buffer.current_index) == algorithm.algo.initial_trajectories
    assert not np.asarray(initial.learner_acted).any()
    np.testing.assert_array_equal(initial.actions, initial.expert_actions)
    assert len(np.unique(np.asarray(initial.expert_actions))) > 1  # the expert really moves


@pytest.mark.timeout(300)
def test_learner_fraction_follows_one_minus_beta(iterated):
    algorithm, states, metrics = iterated
    for k in range(3):
        beta = float(dagger.beta_at(algorithm.algo, k))
        added = _added_in(algorithm, states[k + 1], k)
        fraction = float(np.asarray(added.learner_acted).mean())  # 16 episodes x 50 steps of per-env draws
        assert abs(fraction - (1.0 - beta)) < 0.08, (k, beta, fraction)
        assert metrics[k]["beta"] == pytest.approx(beta)
        assert metrics[k]["learner_fraction"] == pytest.approx(fraction)
    assert metrics[0]["learner_fraction"] == 0.0  # β = 1 in the first iteration


@pytest.mark.timeout(300)
def test_collection_uses_the_latest_parameters(iterated):
    algorithm, states, _ = iterated
    changed = []
    for k in (1, 2):
        added = _added_in(algorithm, states[k + 1], k)
        acted = np.asarray(added.learner_acted)  # [M, T]
        executed = np.asarray(added.actions)
        current = _greedy(algorithm, states[k].params, added)
        initial = _greedy(algorithm, states[0].params, added)
        # learner steps: exactly the greedy actions of the parameters the iteration started with
        np.testing.assert_array_equal(executed[acted], current[acted])
        # expert steps: the labels
        np.testing.assert_array_equal(executed[~acted], np.asarray(added.expert_actions)[~acted])
        changed.append(np.mean(current[acted] != initial[acted]))
    # ...which differ from the initial parameters' actions, so a stale-parameter bug would fail the check above
    assert min(changed) > 0.05, changed
    assert int(states[3].iteration) == 3


@pytest.mark.timeout(300)
def test_training_fits_the_expert_labels(iterated):
    _, _, metrics = iterated
    losses = [m["loss"] for m in metrics]
    assert all(np.isfinite(losses))
    assert losses[-1] < losses[0]
    assert metrics[0]["loss"] < np.log(5.0) + 0.1  # cross-entropy starts near log(A)


def test_behaviour_cloning_never_runs_the_learner_in_collection():
    config = _tiny_config(beta_schedule="constant-1")
    algorithm = engine.build_algorithm(config)
    assert not algorithm.learner_acts
    assert algorithm.env_steps_per_update == 16 * 50


# ---------------------------------------------------------------------------------------------------------------
# The engine (vmapped seeds, evaluation, checkpoints, resume) and every architecture


@pytest.mark.timeout(400)
def test_engine_trains_vmapped_seeds_checkpoints_and_resumes_exactly(tmp_path):
    config = _tiny_config("mining", "cash", seeds=2, iterations=2)
    run = engine.run(engine.build_algorithm(config), config, run_dir=tmp_path / "run")
    assert run.updates_done == 2
    np.testing.assert_array_equal(run.states[0].iteration, [2, 2])
    betas = [row["train/beta"] for row in run.rows if "train/beta" in row]
    np.testing.assert_allclose(betas, [[1.0, 1.0], [0.5, 0.5]])  # β from each seed's own traced iteration count
    ood = run.final_eval["metrics"]["eval_ood/team_return"]["per_seed"]
    assert len(ood) == 2 and ood[0] != ood[1]  # two independent vmapped seeds
    assert "eval_id/makespan" in run.final_eval["metrics"]
    # Resuming the run from its last checkpoint (final_eval.json removed: a finished run is left alone) restores every
    # seed's state (params, optimiser, FIFO buffer) and re-evaluates it with the same keys: identical numbers.
    (tmp_path / "run" / "final_eval.json").unlink()
    resumed = engine.resume(tmp_path / "run")
    assert resumed.final_eval["metrics"] == run.final_eval["metrics"]
    restored, final = resumed.states[0], run.states[0]
    np.testing.assert_array_equal(restored.buffer.experience.expert_actions, final.buffer.experience.expert_actions)
    np.testing.assert_array_equal(restored.buffer.current_index, final.buffer.current_index)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("architecture", ["rnn-exp", "rnn-imp", "rnn-id", "indv"])
def test_every_architecture_runs_an_iteration(architecture):
    # One fixed team per seed for every architecture (INDV and RNN-ID need it): the envs and the expert are shared
    # by all DAgger objects of the task, so the initial expert collection with a team compiles once.
    config = config_lib.apply_overrides(_tiny_config("firefighting", architecture),
                                        {"task": {"team_sampling": "fixed-per-seed"}})
    algorithm = engine.build_algorithm(config)
    team = algorithm.team(algorithm.init(jax.random.PRNGKey(1), 0))
    state, metrics = jax.jit(algorithm.update)(algorithm.init(jax.random.PRNGKey(1), 0))
    assert np.isfinite(float(metrics["loss"])) and 0.0 <= float(metrics["accuracy"]) <= 1.0
    assert int(state.iteration) == 1
    caps = np.asarray(state.buffer.experience.inputs.capabilities[0, :32])  # initial + iteration-0 episodes
    np.testing.assert_allclose(caps, np.broadcast_to(team, caps.shape))  # collected with the seed's team only


def test_param_ema_is_the_bias_corrected_average_of_the_gradient_steps_and_is_the_policy():
    """With ``param_ema=d`` and one gradient step per iteration, after two iterations the policy's parameters are
    the bias-corrected EMA of the two steps' parameters, (d·p1 + p2) / (1 + d), while the live parameters are the same
    as without averaging (iteration 1 collects with β = 1; iteration 2 with the average of one step = p1 itself)."""
    decay = 0.7
    plain = engine.build_algorithm(_tiny_config(iterations=2, updates_per_iteration=1))
    averaged = engine.build_algorithm(_tiny_config(iterations=2, updates_per_iteration=1, param_ema=decay))
    key = jax.random.PRNGKey(3)
    plain_states, averaged_states = [plain.init(key, 0)], [averaged.init(key, 0)]
    for _ in range(2):
        plain_states.append(jax.jit(plain.update)(plain_states[-1])[0])
        averaged_states.append(jax.jit(averaged.update)(averaged_states[-1])[0])
    p1, p2 = (jax.tree.leaves(s.params) for s in plain_states[1:])
    params_of, _ = averaged.policy()
    for got, live, a, b in zip(jax.tree.leaves(params_of(averaged_states[2])),
                               jax.tree.leaves(averaged_states[2].params), p1, p2):
        np.testing.assert_allclose(live, b, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(got, (decay * np.asarray(a) + np.asarray(b)) / (1 + decay), rtol=1e-4, atol=1e-6)
    assert not np.allclose(jax.tree.leaves(params_of(averaged_states[2]))[0], p2[0])  # the average is not p2
    assert plain.policy()[0](plain_states[2]) is plain_states[2].params  # off: the last parameters


@pytest.mark.parametrize("bad", [-0.1, 1.0, 1.5])
def test_param_ema_outside_zero_one_is_a_one_line_error(bad):
    with pytest.raises(ValueError, match=r"algorithm.param_ema must be in \[0, 1\).*" + str(bad)):
        engine.build_algorithm(_tiny_config(param_ema=bad))
