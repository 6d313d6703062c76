"""JaxMARL interop: its wrappers accept our envs, and our physics equals its SimpleSpreadMPE step for step."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

jaxmarl = pytest.importorskip("jaxmarl")
baselines = pytest.importorskip("jaxmarl.wrappers.baselines")  # needs gymnax (and six) importable

import cashmarl  # noqa: E402


def test_log_wrapper_accepts_our_env():
    env = baselines.LogWrapper(cashmarl.make("mining"))
    num_envs = 2
    reset = jax.jit(jax.vmap(env.reset))
    step = jax.jit(jax.vmap(env.step))
    obs, state = reset(jax.random.split(jax.random.PRNGKey(0), num_envs))
    assert obs["agent_0"].shape == (num_envs, 20)
    total = np.zeros((num_envs, 4))
    for t in range(50):
        keys = jax.random.split(jax.random.PRNGKey(t + 1), num_envs)
        actions = {a: jax.random.randint(keys[0], (num_envs,), 0, 5) for a in env.agents}
        obs, state, rewards, dones, info = step(keys, state, actions)
        total += np.stack([rewards[a] for a in env.agents], axis=-1)
    assert bool(dones["__all__"].all()) and bool(info["returned_episode"].all())
    np.testing.assert_allclose(info["returned_episode_returns"], total, rtol=1e-5)
    np.testing.assert_array_equal(info["returned_episode_lengths"], 50)
    assert "success" in info and "makespan" in info  # our metrics pass through


def test_physics_matches_simple_spread():
    from jaxmarl.environments.mpe import SimpleSpreadMPE

    accel = 5.0  # simple_spread's default acceleration
    theirs = SimpleSpreadMPE(num_agents=3, num_landmarks=3)
    theirs.collide = jnp.full((6,), False)  # our tasks have no collisions (known_bugs 9)
    ours = cashmarl.make("firefighting")
    _, our_state = ours.reset_to_team(jax.random.PRNGKey(0), jnp.array([[0.1, accel]] * 3))
    _, their_state = theirs.reset(jax.random.PRNGKey(1))
    start = jax.random.uniform(jax.random.PRNGKey(2), (3, 2), minval=-1, maxval=1)
    our_state = our_state.replace(agent_pos=start)
    their_state = their_state.replace(p_pos=their_state.p_pos.at[:3].set(start))
    our_step, their_step = jax.jit(ours.step_env), jax.jit(theirs.step_env)
    actions = jax.random.randint(jax.random.PRNGKey(3), (25, 3), 0, 5)
    for t in range(25):
        act = {a: actions[t, i] for i, a in enumerate(ours.agents)}
        _, our_state, _, _, _ = our_step(jax.random.PRNGKey(t), our_state, act)
        _, their_state, _, _, _ = their_step(jax.random.PRNGKey(t), their_state, act)
        np.testing.assert_allclose(our_state.agent_pos, their_state.p_pos[:3], atol=1e-6)
        np.testing.assert_allclose(our_state.agent_vel, their_state.p_vel[:3], atol=1e-6)


def test_core_does_not_import_jaxmarl():
    import subprocess
    import sys

    code = "import sys, cashmarl, cashmarl.tasks; cashmarl.make('mining'); print('jaxmarl' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
