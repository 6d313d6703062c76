"""Speed optimisations change how the numbers are computed, never which numbers (issue 16).

Each optimisation keeps its previous implementation here, as a plain reference, and one update's gradients (and the
losses) computed both ways must agree within float tolerance, with a fixed seed.
"""

import os
import subprocess
import sys

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.networks import agents as agents_module
from cashmarl.networks import critic as critic_module
from cashmarl.networks import gru
from cashmarl.training import config as config_lib
from cashmarl.training import engine
from cashmarl.training import rollout


def normal(seed, shape):
    return jax.random.normal(jax.random.PRNGKey(seed), shape, jnp.float32)


# ---------------------------------------------------------------------------------------------------------------
# The GRU before its recurrent kernels were stacked: three matmuls per step forward and backward, and a backward that
# recomputed the recurrent projections for all steps.


def reference_gru_recurrence(recurrent_kernels, recurrent_bias, carry, input_gates):
    kernel_r, kernel_z, kernel_n = recurrent_kernels
    input_r, input_z, input_n = input_gates
    reset_gate = jax.nn.sigmoid(input_r + gru._project(carry, kernel_r))
    update_gate = jax.nn.sigmoid(input_z + gru._project(carry, kernel_z))
    candidate = jnp.tanh(input_n + reset_gate * (gru._project(carry, kernel_n) + recurrent_bias))
    return (1.0 - update_gate) * candidate + update_gate * carry


def _reference_forward(recurrent_kernels, recurrent_bias, carry, input_gates, resets):
    def step(previous, step_inputs):
        gates, reset = step_inputs
        new = reference_gru_recurrence(recurrent_kernels, recurrent_bias, gru.reset_carry(previous, reset), gates)
        return new, new

    return jax.lax.scan(step, carry, (input_gates, resets))


def _project_transposed(d, kernel):
    return d @ kernel.T if kernel.ndim == 2 else jnp.einsum("...ng,nhg->...nh", d, kernel)


@jax.custom_vjp
def _reference_scan(recurrent_kernels, recurrent_bias, carry, input_gates, resets):
    return _reference_forward(recurrent_kernels, recurrent_bias, carry, input_gates, resets)


def _reference_fwd(recurrent_kernels, recurrent_bias, carry, input_gates, resets):
    final, carries = _reference_forward(recurrent_kernels, recurrent_bias, carry, input_gates, resets)
    return (final, carries), (recurrent_kernels, recurrent_bias, carry, input_gates, resets, carries)


def _reference_bwd(residuals, cotangents):
    kernels, bias, carry0, (input_r, input_z, input_n), resets, carries = residuals
    d_final, d_carries = cotangents
    kernel_r, kernel_z, kernel_n = kernels
    mask = jnp.reshape(resets.astype(bool), resets.shape + (1,) * (carries.ndim - resets.ndim))
    previous = jnp.where(mask, 0.0, jnp.concatenate([carry0[None], carries[:-1]], axis=0))
    reset_gate = jax.nn.sigmoid(input_r + gru._project(previous, kernel_r))
    update_gate = jax.nn.sigmoid(input_z + gru._project(previous, kernel_z))
    hidden_n = gru._project(previous, kernel_n) + bias
    candidate = jnp.tanh(input_n + reset_gate * hidden_n)
    coef_n = (1.0 - update_gate) * (1.0 - candidate**2)
    coef_z = (previous - candidate) * update_gate * (1.0 - update_gate)
    coef_r = coef_n * hidden_n * reset_gate * (1.0 - reset_gate)
    coef_hn = coef_n * reset_gate
    d_carries = d_carries.at[carries.shape[0] - 1].add(d_final)

    def step(d_next, xs):
        d_out, c_r, c_z, c_hn, z, reset = xs
        d_new = d_out + d_next
        d_previous = (d_new * z + _project_transposed(d_new * c_r, kernel_r)
                      + _project_transposed(d_new * c_z, kernel_z) + _project_transposed(d_new * c_hn, kernel_n))
        return gru.reset_carry(d_previous, reset), d_new

    d_carry0, d_new = jax.lax.scan(
        step, jnp.zeros_like(carry0), (d_carries, coef_r, coef_z, coef_hn, update_gate, resets), reverse=True
    )
    d_r, d_z, d_hn = d_new * coef_r, d_new * coef_z, d_new * coef_hn
    d_kernels = tuple(gru._kernel_gradient(previous, d, k) for d, k in ((d_r, kernel_r), (d_z, kernel_z), (d_hn, kernel_n)))
    return d_kernels, gru._bias_gradient(d_hn, bias), d_carry0, (d_r, d_z, d_new * coef_n), None


_reference_scan.defvjp(_reference_fwd, _reference_bwd)


def reference_scan_gru(recurrent_kernels, recurrent_bias, carry, input_gates, resets):
    return _reference_scan(tuple(recurrent_kernels), recurrent_bias, carry, tuple(input_gates), resets)


def _assert_trees_close(ours, reference, rtol=2e-5, atol=2e-6):
    ours, reference = jax.tree.leaves(ours), jax.tree.leaves(reference)
    assert len(ours) == len(reference) and ours
    for a, b in zip(ours, reference):
        assert a.shape == b.shape
        scale = float(jnp.max(jnp.abs(b))) or 1.0
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=rtol, atol=atol * scale)


@pytest.mark.parametrize("per_robot", [False, True])
@pytest.mark.parametrize("hidden", [5, 32])
def test_stacked_gru_kernels_give_the_previous_values_and_gradients(per_robot, hidden):
    time, batch, robots = 7, 3, 2
    kernel_shape = (robots, hidden, hidden) if per_robot else (hidden, hidden)
    kernels = tuple(normal(10 + i, kernel_shape) * 0.4 for i in range(3))
    bias = normal(13, kernel_shape[:-2] + (hidden,))
    carry0 = normal(14, (batch, robots, hidden))
    gates = tuple(normal(15 + i, (time, batch, robots, hidden)) for i in range(3))
    resets = jnp.asarray(np.random.default_rng(0).random((time, batch)) < 0.3)
    weights = normal(20, (time, batch, robots, hidden)), normal(21, (batch, robots, hidden))

    def loss(scan, kernels, bias, carry0, gates):
        final, carries = scan(kernels, bias, carry0, gates, resets)
        return jnp.sum(weights[0] * jnp.tanh(carries)) + jnp.sum(weights[1] * final)

    args = (kernels, bias, carry0, gates)
    # compiled, as in training (and one compile is cheaper than running the scans op by op)
    value = jax.jit(loss, static_argnums=0)
    gradient = jax.jit(jax.grad(loss, argnums=(1, 2, 3, 4)), static_argnums=0)
    np.testing.assert_allclose(value(gru.scan_gru, *args), value(reference_scan_gru, *args), rtol=1e-6)
    step_ours = gru.gru_recurrence(kernels, bias, carry0, tuple(g[0] for g in gates))
    step_reference = reference_gru_recurrence(kernels, bias, carry0, tuple(g[0] for g in gates))
    _assert_trees_close(step_ours, step_reference)
    _assert_trees_close(gradient(gru.scan_gru, *args), gradient(reference_scan_gru, *args))


# ---------------------------------------------------------------------------------------------------------------
# One MAPPO update's gradients, before and after: the first minibatch of a fixed-seed rollout, actor and critic.


def _mappo(architecture):
    config = config_lib.build_config("mappo", "firefighting", architecture, overrides={
        "algorithm": {"num_envs": 4, "num_minibatches": 2},
        "run": {"num_seeds": 1, "progress": False, "tensorboard": False, "total_timesteps": 4000},
    })
    return engine.build_algorithm(config)


def _first_minibatch(algorithm, state):
    from cashmarl.algorithms.mappo import split_minibatches

    state_after, transitions, _ = jax.jit(algorithm.collect)(state)
    del state_after
    shape = transitions.rewards.shape
    batch = {"inputs": transitions.inputs, "world_state": transitions.world_state, "resets": transitions.resets,
             "actions": transitions.actions, "log_probs": transitions.log_probs, "values": transitions.values,
             "advantages": normal(3, shape), "targets": normal(4, shape)}
    window_start = {"actor": state.actor_carry, "critic": state.critic_carry}
    minibatches, starts = split_minibatches(jax.random.PRNGKey(5), batch, window_start, 2)
    return jax.tree.map(lambda x: x[0], minibatches), jax.tree.map(lambda x: x[0], starts)


def _minibatch_gradients(algorithm, state, batch, start):
    """``(actor loss, critic loss), (actor gradients, critic gradients)`` of one minibatch (the aux metrics are left
    out: approx_kl of a first minibatch is a cancellation near 0, its digits are noise)."""
    def gradients(actor_params, critic_params, batch, start):  # one compiled program, traced anew per call
        (actor_loss, _), actor = jax.value_and_grad(algorithm.actor_loss, has_aux=True)(
            actor_params, batch, start["actor"])
        (critic_loss, _), critic = jax.value_and_grad(algorithm.critic_loss, has_aux=True)(
            critic_params, batch, start["critic"])
        return (actor_loss, critic_loss), (actor, critic)

    return jax.jit(gradients)(state.actor_params, state.critic_params, batch, start)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("architecture", ["cash", "rnn-exp"])
def test_one_mappo_update_has_the_previous_gradients_with_the_previous_gru(architecture, monkeypatch):
    algorithm = _mappo(architecture)
    state = algorithm.init(jax.random.PRNGKey(0), 0)
    # perturb the parameters so that the gates are not near their initial symmetric values
    state = state.replace(actor_params=jax.tree.map(lambda x: x + 0.05 * normal(6, x.shape), state.actor_params))
    batch, start = _first_minibatch(algorithm, state)
    ours = _minibatch_gradients(algorithm, state, batch, start)
    for module in (agents_module, critic_module):
        monkeypatch.setattr(module, "scan_gru", reference_scan_gru)
        monkeypatch.setattr(module, "gru_recurrence", reference_gru_recurrence)
    reference = _minibatch_gradients(algorithm, state, batch, start)
    np.testing.assert_allclose(ours[0], reference[0], rtol=1e-5)
    _assert_trees_close(ours[1], reference[1])


# ---------------------------------------------------------------------------------------------------------------
# MAPPO's epochs before they carried flat parameter vectors: per-leaf parameters, optax.apply_updates per leaf.


def reference_train_epochs(algorithm, state, batch, window_start, key, entropy_coef=None):
    import optax

    from cashmarl.algorithms.mappo import split_minibatches

    def minibatch_step(train, minibatch):
        actor_params, critic_params, actor_opt, critic_opt = train
        batch, start = minibatch
        actor_grads, actor_metrics = jax.grad(algorithm.actor_loss, has_aux=True)(actor_params, batch, start["actor"],
                                                                                  entropy_coef)
        critic_grads, critic_metrics = jax.grad(algorithm.critic_loss, has_aux=True)(
            critic_params, batch, start["critic"])
        updates, actor_opt = algorithm.actor_optimiser.update(actor_grads, actor_opt, actor_params)
        actor_params = optax.apply_updates(actor_params, updates)
        updates, critic_opt = algorithm.critic_optimiser.update(critic_grads, critic_opt, critic_params)
        critic_params = optax.apply_updates(critic_params, updates)
        metrics = {**actor_metrics, **critic_metrics, "grad_norm_actor": optax.tree.norm(actor_grads)}
        return (actor_params, critic_params, actor_opt, critic_opt), metrics

    def epoch(train, epoch_key):
        minibatches = split_minibatches(epoch_key, batch, window_start, algorithm.algo.num_minibatches)
        return jax.lax.scan(minibatch_step, train, minibatches)

    train = (state.actor_params, state.critic_params, state.actor_opt_state, state.critic_opt_state)
    return jax.lax.scan(epoch, train, jax.random.split(key, algorithm.algo.update_epochs))


@pytest.mark.timeout(300)
def test_one_mappo_update_with_flat_parameters_equals_the_per_leaf_update(monkeypatch):
    algorithm = _mappo("cash")
    state = algorithm.init(jax.random.PRNGKey(1), 0)
    ours_state, ours_metrics = jax.jit(algorithm.update)(state)
    monkeypatch.setattr(algorithm, "train_epochs", lambda *a: reference_train_epochs(algorithm, *a))
    reference_state, reference_metrics = jax.jit(algorithm.update)(state)
    assert int(ours_state.update) == 1
    # the same elementwise Adam steps on the same numbers: equal up to summation order of the gradient norm
    _assert_trees_close((ours_state.actor_params, ours_state.critic_params),
                        (reference_state.actor_params, reference_state.critic_params), rtol=1e-6, atol=1e-7)
    _assert_trees_close((ours_state.actor_opt_state, ours_state.critic_opt_state),
                        (reference_state.actor_opt_state, reference_state.critic_opt_state), rtol=1e-6, atol=1e-7)
    assert not jax.tree.all(jax.tree.map(lambda a, b: bool(jnp.all(a == b)), ours_state.actor_params,
                                         state.actor_params))  # the update did change the parameters
    for name in ("actor_loss", "value_loss", "entropy", "grad_norm_actor"):
        np.testing.assert_allclose(ours_metrics[name], reference_metrics[name], rtol=1e-5)


# ---------------------------------------------------------------------------------------------------------------
# Training chunks compiled with LLVM at -O1 (engine.CPU_COMPILER_OPTIONS) instead of XLA's default -O2.


def test_compiler_options_are_the_cpu_options_unless_xla_flags_set_them(monkeypatch):
    if jax.default_backend() != "cpu":
        pytest.skip("the options apply on CPU only")
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
    assert engine.compiler_options() == engine.CPU_COMPILER_OPTIONS
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=2 --xla_backend_optimization_level=0")
    assert engine.compiler_options() == {}  # the user's (or this suite's, tests/conftest.py) level wins


@pytest.mark.timeout(300)
@pytest.mark.parametrize("algo", ["mappo", "qmix"])
def test_a_chunk_compiled_with_the_cpu_options_gives_the_default_compilations_numbers(algo):
    if jax.default_backend() != "cpu":
        pytest.skip("the options apply on CPU only")
    overrides = {"run": {"num_seeds": 1, "progress": False, "tensorboard": False, "total_timesteps": 4000},
                 "network": {"hidden_dim": 16, "hyper_hidden_dim": 8}}
    if algo == "mappo":
        overrides["algorithm"] = {"num_envs": 4, "num_minibatches": 2}
    else:
        overrides["algorithm"] = {"num_envs": 4, "buffer_size": 16, "batch_size": 4}
    algorithm = engine.build_algorithm(config_lib.build_config(algo, "firefighting", "cash", overrides=overrides))
    states = engine._stack([algorithm.init(jax.random.PRNGKey(2), 0)])
    copy = lambda tree: jax.tree.map(lambda x: jnp.array(x, copy=True), tree)  # noqa: E731 (chunks donate)
    # One update: LLVM's -O1 and -O2 may contract multiply-adds differently, so the numbers agree to float
    # tolerance, not bit for bit (and such differences grow over many updates, as any reordering's would). Both
    # levels explicit: the suite's XLA_FLAGS compile everything else at -O0 (tests/conftest.py).
    lowered = engine._chunk_program(algorithm, 1).lower(copy(states))
    ours = lowered.compile(dict(engine.CPU_COMPILER_OPTIONS))(copy(states))
    default = lowered.compile({"xla_backend_optimization_level": 2})(copy(states))
    floats = lambda tree: [x for x in jax.tree.leaves(tree) if jnp.issubdtype(x.dtype, jnp.floating)]  # noqa: E731
    # atol is relative to each leaf's largest entry: Adam's first step divides by sqrt(v), so an entry whose
    # gradient is near zero carries the contraction's rounding at up to ~3e-6 of the leaf's scale (measured
    # 2026-12-23: 3.9e-8 on a leaf of scale 0.0145 in MAPPO's actor parameters).
    _assert_trees_close(floats(ours[0]), floats(default[0]), rtol=1e-5, atol=1e-5)
    for a, b in zip(jax.tree.leaves(ours[0]), jax.tree.leaves(default[0])):
        if not jnp.issubdtype(a.dtype, jnp.floating):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))  # keys, counters, actions taken


def _host_programs(algorithm):
    """An algorithm's once-per-seed host programs that :func:`engine.jit_host` compiles, with example arguments."""
    key = jax.random.PRNGKey(5)
    if hasattr(algorithm, "_init_actor"):  # MAPPO
        return {"actor init": (algorithm.actor.init, (key,)), "critic init": (algorithm.critic.init, (key,))}
    if hasattr(algorithm, "_init_state"):  # QMIX
        team = jnp.zeros((algorithm.num_agents, algorithm.train_env.num_capabilities), jnp.float32)
        return {"init": (algorithm._init_state, (key, team))}
    return {"parameter init": (algorithm.agent_network.init, (key,))}  # DAgger: op by op before


@pytest.mark.timeout(300)
@pytest.mark.parametrize("algo, architecture", [("mappo", "cash"), ("qmix", "cash"), ("dagger", "cash"),
                                                ("dagger", "indv")])
def test_inits_compiled_with_the_cpu_options_are_the_previous_inits_bit_for_bit(algo, architecture):
    """``engine.jit_host``: the inits at -O1 give exactly the numbers of the -O2 jit they replace (MAPPO, QMIX) and of
    the op-by-op init (DAgger, whose every primitive XLA compiled at -O2 before): random draws, QR and scaling have
    no multiply-adds to contract differently."""
    if jax.default_backend() != "cpu":
        pytest.skip("the options apply on CPU only")
    overrides = {"run": {"num_seeds": 1, "progress": False, "tensorboard": False},
                 "network": {"hidden_dim": 16, "hyper_hidden_dim": 8}}
    preset = "cpu" if algo == "dagger" else "paper"
    config = config_lib.build_config(algo, "mining", architecture, overrides=overrides, preset_name=preset)
    algorithm = engine.build_algorithm(config)
    for name, (fn, args) in _host_programs(algorithm).items():
        lowered = jax.jit(fn).lower(*args)
        ours = lowered.compile(dict(engine.CPU_COMPILER_OPTIONS))(*args)
        previous = lowered.compile({"xla_backend_optimization_level": 2})(*args)
        leaves = jax.tree.leaves(ours)
        assert len(leaves) == len(jax.tree.leaves(previous)) and leaves, name
        for a, b in zip(leaves, jax.tree.leaves(previous)):
            if jax.dtypes.issubdtype(a.dtype, jax.dtypes.prng_key):
                a, b = jax.random.key_data(a), jax.random.key_data(b)
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=name)


_OP_BY_OP_CHECK = """
import jax, numpy as np
from cashmarl.training import config as config_lib, engine
config = config_lib.build_config("dagger", "mining", "{architecture}", preset_name="cpu",
                                 overrides={{"network": {{"hidden_dim": 16, "hyper_hidden_dim": 8}}}})
network = engine.build_algorithm(config).agent_network
key = jax.random.PRNGKey(5)
pairs = list(zip(jax.tree.leaves(network.init(key)), jax.tree.leaves(engine.jit_host(network.init)(key))))
print(len(pairs), all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in pairs))
"""


@pytest.mark.timeout(300)
@pytest.mark.parametrize("architecture", ["cash", "indv"])
def test_dagger_init_in_one_program_is_its_op_by_op_init_bit_for_bit(architecture):
    """DAgger initialised its parameters op by op, each primitive compiled at XLA's default -O2; ``jit_host`` makes
    it one -O1 program with the same numbers. In a process of its own: this suite compiles everything at -O0."""
    if jax.default_backend() != "cpu":
        pytest.skip("the options apply on CPU only")
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    result = subprocess.run([sys.executable, "-c", _OP_BY_OP_CHECK.format(architecture=architecture)], env=env,
                            capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr[-2000:]
    count, equal = result.stdout.split()[-2:]
    assert int(count) > 0 and equal == "True", result.stdout


# ---------------------------------------------------------------------------------------------------------------
# The episode loop before it split every step's keys (and drew the acting noise) for all steps before the loop: one
# threefry while loop per step and key on CPU. The same keys, so the same actions and transitions, bit for bit.


def _drawing_inside(act, act_randomness):
    def act_with_key(carry, states, inputs, resets, key):
        return act(carry, states, inputs, resets, act_randomness(key))

    return act_with_key


def reference_play(env, act, carry, key, episodes: int, teams=None, *, length=None, keep_inputs=True,
                   split_step_key=rollout._split_act_env, start=None, auto_reset=False, reset_states=None,
                   act_randomness=None):
    if act_randomness is not None:  # the previous acting functions drew their noise inside, from their key
        act = _drawing_inside(act, act_randomness)
    if reset_states is not None and not auto_reset:
        raise ValueError("reset_states needs auto_reset=True (without it no episode is reset during the loop)")
    if start is not None and teams is not None:
        raise ValueError("give teams or start, not both: a window that goes on keeps the teams of its states")
    if start is None:
        key_reset, key_steps = jax.random.split(key)
        reset_keys = jax.random.split(key_reset, episodes)
        if teams is None:
            _, state = jax.vmap(env.reset)(reset_keys)
        else:
            teams = rollout._broadcast_teams(teams, episodes, env.num_agents, env.num_capabilities)
            _, state = jax.vmap(env.reset_to_team)(reset_keys, teams)
        first_resets = jnp.ones((episodes,), bool)
    else:
        state, first_resets = start
        key_steps = key
        chex.assert_shape(first_resets, (episodes,))

    def one_step(loop, step_key):
        state, carry, resets = loop
        key_act, key_env, *key_reset = split_step_key(step_key)
        inputs = jax.vmap(env.policy_inputs)(state)
        carry, actions, extras = act(carry, state, inputs, resets, key_act)
        chex.assert_shape(actions, (episodes, env.num_agents))
        env_keys = jax.random.split(key_env, episodes)
        if not auto_reset:
            _, state, rewards, dones, info = jax.vmap(env.step_env)(env_keys, state, actions)
        elif reset_states is None:
            _, state, rewards, dones, info = jax.vmap(env.step)(env_keys, state, actions)
        else:
            fresh = reset_states(key_reset[0])
            _, state, rewards, dones, info = jax.vmap(env.step)(env_keys, state, actions, fresh)
        transition = rollout.Transition(
            inputs=inputs if keep_inputs else None,
            resets=resets,
            actions=actions,
            rewards=jnp.stack([rewards[agent] for agent in env.agents], axis=-1),
            team_rewards=sum(rewards[agent] for agent in env.agents),
            dones=dones["__all__"],
            info=info,
            extras=extras,
        )
        next_resets = dones["__all__"] if auto_reset else jnp.zeros((episodes,), bool)
        return (state, carry, next_resets), transition

    steps = env.max_steps if length is None else length
    (state, carry, _), transitions = jax.lax.scan(
        one_step, (state, carry, first_resets), jax.random.split(key_steps, steps)
    )
    return carry, state, transitions


def _collect_with_reference_play(algorithm, state, monkeypatch):
    from cashmarl.algorithms import mappo as mappo_module

    with monkeypatch.context() as patch:
        patch.setattr(mappo_module.shared_rollout, "play", reference_play)
        return jax.jit(algorithm.collect)(state)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("windows_cross_episodes", [False, True])
def test_mappo_collection_with_keys_split_before_the_loop_is_the_previous_collection(windows_cross_episodes,
                                                                                     monkeypatch):
    overrides = {"algorithm": {"num_envs": 4, "num_minibatches": 2, "windows_cross_episodes": windows_cross_episodes},
                 "run": {"num_seeds": 1, "progress": False, "tensorboard": False, "total_timesteps": 4000}}
    algorithm = engine.build_algorithm(config_lib.build_config("mappo", "firefighting", "cash", overrides=overrides))
    state = algorithm.init(jax.random.PRNGKey(3), 0)
    ours = jax.jit(algorithm.collect)(state)
    reference = _collect_with_reference_play(algorithm, state, monkeypatch)
    for a, b in zip(jax.tree.leaves(ours), jax.tree.leaves(reference)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert len(np.unique(np.asarray(ours[1].actions))) > 1  # sampled, not constant


@pytest.mark.timeout(300)
def test_greedy_evaluation_with_keys_split_before_the_loop_is_the_previous_evaluation(monkeypatch):
    from cashmarl.training import rollout as rollout_module

    algorithm = _mappo("cash")
    state = algorithm.init(jax.random.PRNGKey(4), 0)
    evaluate = lambda: jax.jit(algorithm.evaluate, static_argnums=2)(state, jax.random.PRNGKey(5), 4)  # noqa: E731
    ours = evaluate()
    monkeypatch.setattr(rollout_module, "play", reference_play)
    reference = evaluate()
    assert ours.keys() == reference.keys()
    for name in ours:
        np.testing.assert_array_equal(np.asarray(ours[name]), np.asarray(reference[name]))


@pytest.mark.timeout(300)
def test_qmix_update_with_exploration_drawn_before_the_loop_is_the_previous_update(monkeypatch):
    overrides = {"algorithm": {"num_envs": 4, "buffer_size": 16, "batch_size": 4, "epsilon_anneal_transitions": 400},
                 "network": {"hidden_dim": 16, "hyper_hidden_dim": 8},
                 "run": {"num_seeds": 1, "progress": False, "tensorboard": False, "total_timesteps": 4000}}
    algorithm = engine.build_algorithm(config_lib.build_config("qmix", "firefighting", "cash", overrides=overrides))
    state = algorithm.init(jax.random.PRNGKey(6), 0)
    ours = jax.jit(algorithm.update)(state)
    exploring = algorithm._exploring_policy

    def previous_policy(epsilon):  # the acting function drew its exploration from its key, inside the loop
        policy = exploring(epsilon)
        return rollout.Policy(init_carry=policy.init_carry, act=_drawing_inside(policy.act, policy.randomness))

    monkeypatch.setattr(algorithm, "_exploring_policy", previous_policy)
    monkeypatch.setattr(rollout, "play", reference_play)
    reference = jax.jit(algorithm.update)(state)
    for a, b in zip(jax.tree.leaves(ours), jax.tree.leaves(reference)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
