"""MAPPO: kernels (categorical, PPO losses, minibatching) and end-to-end tiny runs on the shared engine."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.algorithms import mappo


# ---------------------------------------------------------------------------------------------------------------
# Categorical helpers


def test_categorical_log_prob_and_entropy_match_numpy():
    rng = np.random.default_rng(0)
    logits = rng.normal(size=(4, 3, 5)).astype(np.float32) * 3
    actions = rng.integers(0, 5, size=(4, 3))
    probs = np.exp(logits - logits.max(-1, keepdims=True))
    probs /= probs.sum(-1, keepdims=True)
    expected_log_prob = np.log(np.take_along_axis(probs, actions[..., None], -1)[..., 0])
    expected_entropy = -(probs * np.log(probs)).sum(-1)
    np.testing.assert_allclose(mappo.categorical_log_prob(logits, actions), expected_log_prob, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(mappo.categorical_entropy(logits), expected_entropy, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(mappo.categorical_mode(logits), logits.argmax(-1))


def test_categorical_entropy_is_finite_for_extreme_logits():
    logits = jnp.array([[0.0, -1e9, -1e9, -1e9, -1e9], [0.0, 0.0, 0.0, 0.0, 0.0]])
    entropy = mappo.categorical_entropy(logits)
    assert np.all(np.isfinite(entropy))
    np.testing.assert_allclose(entropy, [0.0, np.log(5.0)], atol=1e-6)


def test_categorical_sample_follows_the_distribution():
    logits = jnp.log(jnp.array([0.1, 0.2, 0.3, 0.4, 1e-9]))
    samples = mappo.categorical_sample(jax.random.PRNGKey(0), jnp.broadcast_to(logits, (20000, 5)))
    frequencies = np.bincount(np.asarray(samples), minlength=5) / samples.size
    np.testing.assert_allclose(frequencies, [0.1, 0.2, 0.3, 0.4, 0.0], atol=0.015)


# ---------------------------------------------------------------------------------------------------------------
# PPO losses


def test_surrogate_at_ratio_one_is_minus_mean_advantage():
    rng = np.random.default_rng(1)
    log_probs = jnp.asarray(rng.normal(size=(7, 3)), jnp.float32)
    advantages = jnp.asarray(rng.normal(size=(7, 3)) + 0.5, jnp.float32)
    loss, clip_fraction = mappo.clipped_surrogate_loss(log_probs, log_probs, advantages, clip_eps=0.2)
    np.testing.assert_allclose(loss, -np.mean(advantages), rtol=1e-6)
    assert float(clip_fraction) == 0.0
    # ...and its gradient w.r.t. the log-probabilities is -A/n (the policy-gradient estimator).
    grad = jax.grad(lambda lp: mappo.clipped_surrogate_loss(lp, log_probs, advantages, 0.2)[0])(log_probs)
    np.testing.assert_allclose(grad, -np.asarray(advantages) / advantages.size, rtol=1e-5)


@pytest.mark.parametrize(
    "ratio,advantage,clipped",
    [
        (1.3, 1.0, True),  # positive advantage, ratio above 1 + eps: no incentive to grow further
        (0.7, -1.0, True),  # negative advantage, ratio below 1 - eps: no incentive to shrink further
        (1.3, -1.0, False),  # pessimistic side stays unclipped
        (0.7, 1.0, False),
        (1.1, 1.0, False),  # inside the trust region
        (0.9, -1.0, False),
    ],
)
def test_surrogate_clip_engages_beyond_one_plus_minus_eps(ratio, advantage, clipped):
    old = jnp.zeros((1,))
    adv = jnp.full((1,), advantage)

    def loss(log_prob):
        return mappo.clipped_surrogate_loss(log_prob, old, adv, clip_eps=0.2)[0]

    log_prob = jnp.log(jnp.full((1,), ratio))
    grad = float(jax.grad(loss)(log_prob)[0])
    if clipped:
        assert grad == 0.0
        np.testing.assert_allclose(loss(log_prob), -(1 + np.sign(ratio - 1) * 0.2) * advantage, rtol=1e-6)
    else:
        np.testing.assert_allclose(grad, -ratio * advantage, rtol=1e-5)
        np.testing.assert_allclose(loss(log_prob), -ratio * advantage, rtol=1e-6)
    _, fraction = mappo.clipped_surrogate_loss(log_prob, old, adv, clip_eps=0.2)
    assert float(fraction) == (1.0 if abs(ratio - 1) > 0.2 else 0.0)


def test_value_loss_takes_the_pessimistic_clipped_term():
    old_values = jnp.array([0.0, 0.0, 0.0, 1.0])
    values = jnp.array([0.5, 0.1, -0.5, 1.05])
    targets = jnp.array([1.0, 1.0, 1.0, 0.0])
    loss = mappo.clipped_value_loss(values, old_values, targets, clip_eps=0.2)
    clipped = old_values + np.clip(values - old_values, -0.2, 0.2)
    expected = 0.5 * np.mean(np.maximum((values - targets) ** 2, (clipped - targets) ** 2))
    np.testing.assert_allclose(loss, expected, rtol=1e-6)
    # Moving beyond the clip range in the helpful direction brings no gradient (first element: clip term dominates).
    grad = jax.grad(lambda v: mappo.clipped_value_loss(v, old_values, targets, 0.2))(values)
    assert float(grad[0]) == 0.0
    assert float(grad[1]) != 0.0


def test_normalise_advantages():
    advantages = jnp.array([[1.0, 2.0], [3.0, 10.0]])
    normalised = mappo.normalise_advantages(advantages)
    np.testing.assert_allclose(normalised.mean(), 0.0, atol=1e-6)
    np.testing.assert_allclose(normalised.std(), 1.0, atol=1e-4)
    np.testing.assert_allclose(normalised, (advantages - 4.0) / (np.std(advantages) + 1e-8), rtol=1e-6)


# ---------------------------------------------------------------------------------------------------------------
# Minibatching: split over envs (whole teams), full sequences kept


def test_minibatches_partition_envs_and_keep_sequences():
    T, E, N = 5, 8, 3
    batch = {
        "sequence": jnp.arange(T)[:, None, None] * 100 + jnp.arange(E)[None, :, None] + jnp.zeros((T, E, N)),
        "env_id": jnp.broadcast_to(jnp.arange(E)[None, :], (T, E)),
    }
    start = {"carry": jnp.arange(E)[:, None] * jnp.ones((E, 2))}
    trajectories, starts = mappo.split_minibatches(jax.random.PRNGKey(3), batch, start, num_minibatches=4)
    assert trajectories["sequence"].shape == (4, T, 2, N)
    assert starts["carry"].shape == (4, 2, 2)
    env_ids = np.asarray(trajectories["env_id"])  # [M, T, E/M]
    # Every env appears in exactly one minibatch, with its whole sequence in time order.
    np.testing.assert_array_equal(np.sort(env_ids[:, 0, :].ravel()), np.arange(E))
    np.testing.assert_array_equal(env_ids, np.broadcast_to(env_ids[:, :1, :], env_ids.shape))
    seq = np.asarray(trajectories["sequence"])
    np.testing.assert_array_equal(seq[:, :, :, 0] - env_ids, np.broadcast_to(np.arange(T)[None, :, None] * 100, env_ids.shape))
    # The starting carry travels with its env.
    np.testing.assert_array_equal(np.asarray(starts["carry"])[:, :, 0], env_ids[:, 0, :])
    # A different key gives a different split.
    other, _ = mappo.split_minibatches(jax.random.PRNGKey(4), batch, start, num_minibatches=4)
    assert not np.array_equal(np.asarray(other["env_id"]), env_ids)


def test_minibatches_reject_an_uneven_split():
    batch = {"x": jnp.zeros((5, 6))}
    with pytest.raises(ValueError, match="num_minibatches"):
        mappo.split_minibatches(jax.random.PRNGKey(0), batch, {"c": jnp.zeros((6,))}, num_minibatches=4)


def test_learning_rate_schedule_matches_reference_steps():
    schedule = mappo.annealed_learning_rate(2e-3, num_updates=10, steps_per_update=16, anneal=True)
    np.testing.assert_allclose(schedule(0), 2e-3)
    np.testing.assert_allclose(schedule(15), 2e-3)  # constant within an update (reference: count // (E·M))
    np.testing.assert_allclose(schedule(16), 2e-3 * 0.9, rtol=1e-6)
    np.testing.assert_allclose(schedule(159), 2e-3 * 0.1, rtol=1e-5)
    constant = mappo.annealed_learning_rate(2e-3, num_updates=10, steps_per_update=16, anneal=False)
    np.testing.assert_allclose(constant(100), 2e-3)


# ---------------------------------------------------------------------------------------------------------------
# End to end on tiny budgets (tiny widths; compile time dominates, so every compiled function is shared)

from cashmarl.training import engine  # noqa: E402
from cashmarl.training.config import build_config  # noqa: E402

ARCHITECTURES = ("cash", "rnn-exp", "rnn-imp", "rnn-id", "indv")
TINY_NETWORK = {"hidden_dim": 8, "hyper_hidden_dim": 4}
QUIET_RUN = {"progress": False, "tensorboard": False, "eval_episodes": 2}


def tiny_config(architecture, algorithm=None, run=None):
    return build_config(
        "mappo",
        "firefighting",
        architecture,
        overrides={
            "network": TINY_NETWORK,
            "algorithm": {"num_envs": 4, "num_minibatches": 2, "update_epochs": 2, **(algorithm or {})},
            "run": {**QUIET_RUN, **(run or {})},
        },
    )


class Compiled:
    """One algorithm with its jitted functions, built once per architecture for the whole module."""

    def __init__(self, architecture, algorithm=None):
        config = tiny_config(architecture, algorithm, {"total_timesteps": 400})
        self.algorithm = engine.build_algorithm(config)
        self.state = self.algorithm.init(jax.random.PRNGKey(7), seed=0)
        self.update = jax.jit(self.algorithm.update)
        self.evaluate = jax.jit(self.algorithm.evaluate)


@pytest.fixture(scope="module")
def compiled():
    cache = {}

    def get(architecture, **algorithm):
        key = (architecture, tuple(sorted(algorithm.items())))
        if key not in cache:
            cache[key] = Compiled(architecture, algorithm)
        return cache[key]

    return get


@pytest.mark.timeout(600)
@pytest.mark.parametrize("architecture", [a for a in ARCHITECTURES if a != "cash"])  # cash: the engine runs below
def test_tiny_run_of_every_architecture_has_finite_metrics(compiled, architecture):
    c = compiled(architecture)
    state, metrics = c.update(c.state)
    state, metrics = c.update(state)
    for name, value in metrics.items():
        assert np.isfinite(value), f"{architecture}: train metric {name} = {value}"
    assert int(state.update) == 2
    assert float(metrics["episodes"]) == 4.0  # one whole episode per env and window
    assert 0.0 < float(metrics["entropy"]) <= np.log(5) + 1e-5
    if architecture == "indv":  # greedy evaluation of a fixed-team seed (cash is evaluated by the engine test)
        evaluation = c.evaluate(state, jax.random.PRNGKey(1))
        assert {"eval_id/success", "eval_ood/success", "eval_id/team_return"} <= set(evaluation)
        for name, value in evaluation.items():
            assert np.isfinite(value), f"{architecture}: eval metric {name} = {value}"
    moved = jax.tree.map(lambda a, b: float(jnp.abs(a - b).max()), state.actor_params, c.state.actor_params)
    assert max(jax.tree.leaves(moved)) > 0
    if c.algorithm.fixed_teams:  # INDV / RNN-ID: every training episode of the seed is played by its one team
        team = np.asarray(state.team)
        assert team.any()
        np.testing.assert_array_equal(np.asarray(state.env_state.capabilities), np.broadcast_to(team, (4, *team.shape)))


@pytest.mark.timeout(300)
def test_hidden_states_reset_at_episode_boundaries_and_carry_across_windows(compiled):
    # Windows of 60 steps carry on across 50-step episodes (windows_cross_episodes): resets land mid-window.
    c = compiled("rnn-exp", rollout_length=60, windows_cross_episodes=True)
    algorithm = c.algorithm
    collect = jax.jit(algorithm.collect)
    unroll = jax.jit(algorithm.actor.unroll)

    def learner_log_probs(state, start_carry, transitions, resets):
        _, logits = unroll(state.actor_params, start_carry, transitions.inputs, resets)
        return np.asarray(mappo.categorical_log_prob(logits, transitions.actions))

    state = c.state
    for window in range(2):  # global steps 0-59, then 60-119 (episodes end on steps 49 and 99)
        start_carry = state.actor_carry
        state, transitions, _ = collect(state)
        global_step = window * 60 + np.arange(60)
        dones = np.asarray(transitions.dones)
        np.testing.assert_array_equal(dones, np.broadcast_to(((global_step + 1) % 50 == 0)[:, None], dones.shape))
        resets = np.asarray(transitions.resets)
        np.testing.assert_array_equal(resets, np.broadcast_to((global_step % 50 == 0)[:, None], resets.shape))
        # The learner, unrolling from the window's starting carry with the stored resets, reproduces the acting
        # log-probabilities exactly (PPO's ratio starts at 1), also when the window starts mid-episode.
        np.testing.assert_allclose(
            learner_log_probs(state, start_carry, transitions, transitions.resets),
            np.asarray(transitions.log_probs),
            atol=1e-5,
        )
        if window == 1:
            assert float(jnp.abs(start_carry).max()) > 0  # the second window really starts from a carried state
            # Without the reset at the boundary (step 100 = index 40) the policy after it changes; before it not.
            no_reset = learner_log_probs(state, start_carry, transitions, jnp.zeros_like(transitions.resets))
            stored = np.asarray(transitions.log_probs)
            np.testing.assert_allclose(no_reset[:40], stored[:40], atol=1e-5)
            assert np.abs(no_reset[40:] - stored[40:]).max() > 1e-4


def _reference_collect_across_episodes(algorithm, state):
    """The step loop ``windows_cross_episodes=true`` had before it went through ``rollout.play`` (kept verbatim as
    the reference): auto-resetting steps from the last window's envs, fixed teams reset through ``_reset``."""
    env, E = algorithm.env, algorithm.algo.num_envs
    act = algorithm._act(state)

    def one_step(carry, step_key):
        env_state, actor_carry, critic_carry, starts, episode_return = carry
        key_act, key_env, key_reset = jax.random.split(step_key, 3)
        inputs = jax.vmap(env.policy_inputs)(env_state)
        (actor_carry, critic_carry), actions, extras = act((actor_carry, critic_carry), env_state, inputs,
                                                           starts, algorithm._act_randomness(key_act))
        env_keys = jax.random.split(key_env, E)
        if algorithm.fixed_teams:
            fresh = algorithm._reset(key_reset, state.team)
            _, env_state, rewards, dones, info = jax.vmap(env.step)(env_keys, env_state, actions, fresh)
        else:
            _, env_state, rewards, dones, info = jax.vmap(env.step)(env_keys, env_state, actions)
        rewards = jnp.stack([rewards[agent] for agent in env.agents], axis=-1)
        done = dones["__all__"]
        episode_return = episode_return + rewards.sum(-1)
        transition = mappo.Transition(inputs=inputs, world_state=extras["world_state"], resets=starts,
                                      actions=actions, log_probs=extras["log_probs"], values=extras["values"],
                                      rewards=rewards, dones=done, team_return=episode_return, info=info)
        episode_return = jnp.where(done, 0.0, episode_return)
        return (env_state, actor_carry, critic_carry, done, episode_return), transition

    key, rollout_key = jax.random.split(state.key)
    carry = (state.env_state, state.actor_carry, state.critic_carry, state.episode_start, state.episode_return)
    carry, transitions = jax.lax.scan(one_step, carry, jax.random.split(rollout_key, algorithm.algo.rollout_length))
    env_state, actor_carry, critic_carry, starts, episode_return = carry
    final_world = algorithm.world_state(jax.vmap(env.policy_inputs)(env_state))
    _, last_value = algorithm.critic.step(state.critic_params, critic_carry, final_world, starts)
    new_state = state.replace(env_state=env_state, actor_carry=actor_carry, critic_carry=critic_carry,
                              episode_start=starts, episode_return=episode_return, key=key)
    return new_state, transitions, last_value


@pytest.mark.timeout(600)
@pytest.mark.parametrize("architecture", ["rnn-exp", "rnn-id"])  # teams drawn per episode / one fixed team per seed
def test_windows_across_episodes_collect_exactly_what_the_old_step_loop_did(compiled, architecture):
    # windows_cross_episodes goes through the shared rollout.play (auto_reset, start): no number may change.
    c = compiled(architecture, rollout_length=60, windows_cross_episodes=True)
    shared, reference = jax.jit(c.algorithm.collect), jax.jit(
        lambda state: _reference_collect_across_episodes(c.algorithm, state))
    state = c.state
    for window in range(2):  # the second window starts mid-episode, with a carried return and hidden state
        got, want = shared(state), reference(state)  # (state after the window, transitions, bootstrap value)
        jax.tree.map(lambda a, b: np.testing.assert_array_equal(np.asarray(a), np.asarray(b)), got, want)
        state = got[0]
    assert float(jnp.abs(state.episode_return).max()) > 0  # window 2 ended mid-episode (step 120 of 50-step ones)
    assert bool(np.asarray(got[1].resets).any()) and bool(np.asarray(got[1].dones).any())


def test_play_rejects_contradictory_options():
    import cashmarl
    from cashmarl.training import rollout

    env = cashmarl.make("firefighting")
    key = jax.random.PRNGKey(0)
    with pytest.raises(ValueError, match="reset_states needs auto_reset=True"):
        rollout.play(env, None, None, key, 2, reset_states=lambda k: None)
    _, states = jax.vmap(env.reset)(jax.random.split(key, 2))
    with pytest.raises(ValueError, match="give teams or start, not both"):
        rollout.play(env, None, None, key, 2, teams=jnp.ones((3, 2)), start=(states, jnp.ones((2,), bool)))


@pytest.mark.timeout(600)
def test_cash_on_the_engine_is_deterministic_and_resumes_exactly(tmp_path):
    # Default mode (50-step windows = whole episodes), 2 vmapped seeds, 3 updates in chunks of 1; "kill" after one.
    config = tiny_config("cash", run={"total_timesteps": 600, "chunk_updates": 1, "eval_interval": 400,
                                      "checkpoint_interval": 200, "num_seeds": 2})
    algorithm = engine.build_algorithm(config)
    uninterrupted = engine.run(algorithm, config)
    for name in ("train/team_return", "train/value_loss", "train/actor_loss", "train/success", "eval_ood/success"):
        assert np.all(np.isfinite(uninterrupted.rows[-1][name])), name
    assert not np.array_equal(uninterrupted.rows[-1]["train/value_loss"][0], uninterrupted.rows[-1]["train/value_loss"][1])

    killed = engine.run(algorithm, config, run_dir=tmp_path / "run", stop_after_chunks=1)
    assert killed.stopped_early and killed.updates_done == 1
    # Determinism: a second, separately compiled run of the same seeds logs identical numbers.
    for name, value in uninterrupted.rows[1].items():
        np.testing.assert_array_equal(np.asarray(killed.rows[1][name]), np.asarray(value), err_msg=name)

    resumed = engine.resume(tmp_path / "run")
    assert resumed.updates_done == uninterrupted.updates_done == 3
    assert resumed.final_eval["metrics"] == uninterrupted.final_eval["metrics"]
    last_resumed, last_full = resumed.rows[-1], uninterrupted.rows[-1]
    assert set(last_full) == set(last_resumed)
    for name, value in last_full.items():
        np.testing.assert_array_equal(np.asarray(last_resumed[name]), np.asarray(value), err_msg=name)
    jax.tree.map(
        np.testing.assert_array_equal,
        jax.device_get(resumed.states[0].actor_params),
        jax.device_get(uninterrupted.states[0].actor_params),
    )


def test_presets_follow_the_paper():
    cash = build_config("mappo", "firefighting", "cash")
    rnn = build_config("mappo", "mining", "rnn-exp")
    indv = build_config("mappo", "firefighting", "indv")
    assert (cash.network.hidden_dim, cash.network.hyper_hidden_dim) == (32, 16)
    assert rnn.network.hidden_dim == 128
    assert cash.run.total_timesteps == 10_000_000
    assert indv.task.team_sampling == "fixed-per-seed"
    algo = cash.algorithm
    assert (algo.num_envs, algo.rollout_length, algo.update_epochs, algo.num_minibatches) == (16, 50, 4, 4)
    assert (algo.gamma, algo.gae_lambda, algo.clip_eps, algo.entropy_coef, algo.value_coef) == (0.99, 0.95, 0.2, 0.01, 0.5)
    assert (algo.actor_lr, algo.critic_lr, algo.adam_eps, algo.max_grad_norm) == (2e-3, 2e-3, 1e-5, 0.5)
    # Network built from the preset: generated hidden layer, logits head, critic as wide as the actor.
    from cashmarl.algorithms.mappo import actor_network_config

    actor = actor_network_config(cash)
    assert (actor.generated_layer, actor.head, actor.hidden_dim) == ("hidden", "logits", 32)


def test_bad_configs_are_rejected_with_one_line():
    with pytest.raises(ValueError, match="num_minibatches"):
        build_config("mappo", "firefighting", "cash", overrides={"algorithm": {"num_minibatches": 3}})
    with pytest.raises(ValueError, match="rollout_length"):
        build_config("mappo", "firefighting", "cash", overrides={"algorithm": {"rollout_length": 60}})
    with pytest.raises(ValueError, match="gae_lambda"):
        build_config("mappo", "firefighting", "cash", overrides={"algorithm": {"gae_lambda": 1.5}})
    with pytest.raises(ValueError, match="unknown config key"):
        build_config("mappo", "firefighting", "cash", overrides={"algorithm": {"learning_rate": 1.0}})


def test_entropy_bonus_anneals_linearly_to_its_final_value(compiled):
    constant = compiled("cash").algorithm
    assert constant.entropy_coefficient(jnp.asarray(3)) == constant.algo.entropy_coef  # paper: constant
    config = tiny_config("cash", {"entropy_coef": 0.03, "entropy_coef_final": 0.0}, {"total_timesteps": 1600})
    annealed = engine.build_algorithm(config)
    n = annealed.num_updates
    assert n == 8
    got = [float(annealed.entropy_coefficient(jnp.asarray(u))) for u in range(n + 1)]
    np.testing.assert_allclose(got, [0.03 * (1 - u / n) for u in range(n + 1)], atol=1e-7)
    # the scheduled bonus is the one the update uses and logs
    state = annealed.init(jax.random.PRNGKey(0), seed=0)
    _, metrics = jax.jit(annealed.update)(state.replace(update=jnp.asarray(2, state.update.dtype)))
    assert float(metrics["entropy_coef"]) == pytest.approx(0.03 * (1 - 2 / n))
    with pytest.raises(ValueError, match="entropy_coef_final must be >= 0"):
        tiny_config("cash", {"entropy_coef_final": -0.1})
