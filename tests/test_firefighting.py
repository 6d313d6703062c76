"""Firefighting: MPE physics invariants, hand-built reward and metric cases, fire placement, online capabilities."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cashmarl
from cashmarl.tasks import mpe
from cashmarl.tasks.firefighting import FirefightingState


@pytest.fixture(scope="module")
def ff():
    env = cashmarl.make("firefighting")
    fns = {
        "step_env": jax.jit(env.step_env),
        "rewards": jax.jit(env.rewards),
        "metrics": jax.jit(env.metrics),
        "reset_v": jax.jit(jax.vmap(env.reset)),
    }
    return env, fns


def make_state(agent_pos, capabilities, fire_pos=((0.5, 0.5), (-0.5, -0.5)), fire_radius=(0.25, 0.25),
               agent_vel=None):
    agent_pos = jnp.asarray(agent_pos, jnp.float32)
    return FirefightingState(
        agent_pos=agent_pos,
        agent_vel=jnp.zeros_like(agent_pos) if agent_vel is None else jnp.asarray(agent_vel, jnp.float32),
        fire_pos=jnp.asarray(fire_pos, jnp.float32),
        fire_radius=jnp.asarray(fire_radius, jnp.float32),
        capabilities=jnp.asarray(capabilities, jnp.float32),
        step=jnp.asarray(0, jnp.int32),
    )


def run(ff, state, actions, steps):
    env, fns = ff
    for _ in range(steps):
        _, state, rewards, _, info = fns["step_env"](jax.random.PRNGKey(0), state, jnp.asarray(actions))
    return state, rewards, info


def python_rewards(pos, caps, fire_pos, fire_radius, out=0.5, penalty=1.0, shaping=0.01):
    """Plain-Python version of the reward of mpe_tasks.md §2.6."""
    total = 0.0
    for fire, radius in zip(fire_pos, fire_radius):
        coverage = sum(c[0] for p, c in zip(pos, caps) if np.hypot(p[0] - fire[0], p[1] - fire[1]) < radius)
        total += out if coverage >= radius else penalty * (coverage - radius)
    return [total - shaping * min(np.hypot(p[0] - f[0], p[1] - f[1]) for f in fire_pos) for p in pos]


def test_terminal_speed_is_0_4_times_acceleration(ff):
    caps = [[0.1, 1.0], [0.1, 2.0], [0.1, 3.0]]
    state, _, _ = run(ff, make_state(np.zeros((3, 2)), caps), [2, 4, 1], 60)  # +x, +y, -x
    np.testing.assert_allclose(state.agent_vel[:, 0], [0.4, 0.0, -1.2], atol=1e-5)
    np.testing.assert_allclose(state.agent_vel[:, 1], [0.0, 0.8, 0.0], atol=1e-5)
    assert mpe.terminal_speed(3.0) == pytest.approx(1.2)


def test_noop_keeps_still_and_action_moves_one_step_later(ff):
    caps = [[0.1, 1.0], [0.1, 2.0], [0.1, 3.0]]
    start = make_state([[0.1, 0.2], [0.3, -0.4], [0.0, 0.0]], caps)
    after_one, _, _ = run(ff, start, [0, 2, 3], 1)
    np.testing.assert_array_equal(after_one.agent_pos, start.agent_pos)  # old velocity (0) moves nobody
    np.testing.assert_allclose(after_one.agent_vel, [[0, 0], [0.2, 0], [0, -0.3]], atol=1e-7)
    after_two, _, _ = run(ff, after_one, [0, 0, 0], 1)
    np.testing.assert_allclose(after_two.agent_pos, np.asarray(start.agent_pos) + [[0, 0], [0.02, 0], [0, -0.03]],
                               atol=1e-7)
    np.testing.assert_allclose(after_two.agent_vel, np.asarray(after_one.agent_vel) * 0.75, atol=1e-7)


def test_physics_matches_a_python_loop(ff):
    rng = np.random.default_rng(0)
    caps = [[0.1, 1.0], [0.2, 2.5], [0.3, 0.7]]
    actions = rng.integers(0, 5, size=(20, 3))
    state = make_state(np.zeros((3, 2)), caps)
    pos, vel = np.zeros((3, 2)), np.zeros((3, 2))
    directions = {0: (0, 0), 1: (-1, 0), 2: (1, 0), 3: (0, -1), 4: (0, 1)}
    for t in range(20):
        state, _, _ = run(ff, state, actions[t], 1)
        for i in range(3):
            pos[i] = pos[i] + vel[i] * 0.1
            vel[i] = vel[i] * 0.75 + np.array(directions[int(actions[t, i])]) * caps[i][1] * 0.1
    np.testing.assert_allclose(state.agent_pos, pos, atol=1e-5)
    np.testing.assert_allclose(state.agent_vel, vel, atol=1e-5)


@pytest.mark.parametrize(
    "pos",
    [
        [[0.5, 0.5], [0.5, 0.6], [-0.5, -0.5]],  # fire 0: 0.1 + 0.2 = 0.3 >= 0.25; fire 1: 0.3 >= 0.25
        [[0.5, 0.5], [0.9, 0.9], [0.0, 0.0]],  # fire 0 under-covered (0.1), fire 1 empty
        [[0.5, 0.74], [-0.5, -0.5], [2.0, 2.0]],  # boundary: 0.24 inside; fire 1: 0.2 < 0.25
    ],
)
def test_reward_matches_hand_computation(ff, pos):
    env, fns = ff
    caps = [[0.1, 1.0], [0.2, 2.0], [0.3, 3.0]]
    state = make_state(pos, caps)
    expected = python_rewards(pos, caps, [(0.5, 0.5), (-0.5, -0.5)], [0.25, 0.25])
    np.testing.assert_allclose(fns["rewards"](state), expected, rtol=1e-5, atol=1e-6)


def test_reward_terms_and_shaping_key():
    # everyone at fire 0's centre: fire 0 covered (0.6 >= 0.25), fire 1 uncovered (0 - 0.25)
    state = make_state([[0.5, 0.5]] * 3, [[0.2, 1.0]] * 3)
    env = cashmarl.make("firefighting")
    np.testing.assert_allclose(env.rewards(state), [0.5 - 0.25] * 3, atol=1e-6)
    # the shaping coefficient is read from its configured key (known_bugs 3)
    state = make_state([[0.5, 0.5], [0.5, 0.5], [0.5, 1.0]], [[0.2, 1.0]] * 3)
    shaped = cashmarl.make("firefighting", pos_shaping_factor=1.0, fire_out_reward=2.0)
    np.testing.assert_allclose(shaped.rewards(state), [2.0 - 0.25, 2.0 - 0.25, 2.0 - 0.25 - 0.5], atol=1e-6)


def test_success_threshold_inclusive_by_default_strict_as_option():
    # coverage exactly equals the strength: 0.125 + 0.125 = 0.25 (exact in float32)
    state = make_state([[0.5, 0.5], [0.5, 0.5], [-0.5, -0.5]], [[0.125, 1.0], [0.125, 1.0], [0.25, 1.0]])
    inclusive = cashmarl.make("firefighting").metrics(state)
    strict = cashmarl.make("firefighting", success_threshold="strict").metrics(state)
    assert bool(inclusive["success"]) and float(inclusive["fires_extinguished"]) == 1.0
    assert not bool(strict["success"]) and float(strict["fires_extinguished"]) == 0.0


def test_fires_extinguished_is_the_covered_fraction(ff):
    env, fns = ff
    state = make_state([[0.5, 0.5], [0.5, 0.5], [0.0, 0.0]], [[0.2, 1.0]] * 3)
    metrics = fns["metrics"](state)
    assert not bool(metrics["success"]) and float(metrics["fires_extinguished"]) == 0.5


def test_fire_placement_is_valid_and_never_fails(ff):
    env, fns = ff
    _, states = fns["reset_v"](jax.random.split(jax.random.PRNGKey(7), 2000))
    fire_pos, radius = np.asarray(states.fire_pos), np.asarray(states.fire_radius)
    assert np.all(np.abs(fire_pos) <= 1.0)
    assert np.all((radius >= 0.2) & (radius <= 0.3))
    gap = np.linalg.norm(fire_pos[:, 0] - fire_pos[:, 1], axis=-1) - radius.sum(-1)
    assert np.all(gap > 0)
    np.testing.assert_array_equal(states.agent_pos, 0.0)


def test_placement_with_crowded_fires_stays_in_the_square():
    # three big fires: overlaps are frequent, every fire must still be placed inside [-1, 1]^2
    env = cashmarl.make("firefighting", num_fires=3, fire_radius_range=(0.45, 0.5))
    _, states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 500))
    fire_pos = np.asarray(states.fire_pos)
    assert np.all(np.abs(fire_pos) <= 1.0) and np.all(np.isfinite(fire_pos))
    assert env.observation_space("agent_0").shape == (2 + 4 + 2 + 6 + 3,)


def test_capability_change_mid_episode_changes_physics_and_reward(ff):
    env, fns = ff
    state = make_state([[0.5, 0.5], [0.5, 0.5], [-0.5, -0.5]], [[0.1, 1.0], [0.1, 1.0], [0.3, 1.0]])
    state, rewards_before, info_before = run(ff, state, [2, 0, 0], 3)
    assert not bool(info_before["success"])  # 0.2 < 0.25 on fire 0 (robot 0 still inside)
    boosted = state.replace(capabilities=jnp.asarray([[0.1, 3.0], [0.2, 1.0], [0.3, 1.0]], jnp.float32))
    after, rewards_after, info_after = run(ff, boosted, [2, 0, 0], 1)
    after_same, _, _ = run(ff, state, [2, 0, 0], 1)
    # acceleration 3 instead of 1: three times the velocity gain this step
    gain_boost = float(after.agent_vel[0, 0] - 0.75 * state.agent_vel[0, 0])
    gain_same = float(after_same.agent_vel[0, 0] - 0.75 * state.agent_vel[0, 0])
    assert gain_boost == pytest.approx(3 * gain_same, rel=1e-5)
    assert bool(info_after["success"])  # robot 1's new capacity 0.2 completes fire 0
    assert float(rewards_after["agent_0"]) > float(rewards_before["agent_0"]) + 0.5


def test_twelve_robot_variant():
    env = cashmarl.make("firefighting", num_agents=12, neighbours=3)
    assert env.fire_radius_range == (0.3, 0.4) and env.num_fires == 2
    assert env.observation_space("agent_0").shape == (16,)
    assert env.num_teammates_observed == 3
    assert cashmarl.make("firefighting", num_agents=12, neighbours=3, num_fires=3).task_obs_dim == 19


def test_placement_choice_is_first_free_else_best():
    from cashmarl.tasks.firefighting import _first_free_or_best

    choose = jax.jit(jax.vmap(_first_free_or_best))
    rng = np.random.default_rng(0)
    clearance = rng.normal(size=(200, 6)).astype(np.float32) - 0.8
    clearance[:20] = -np.abs(clearance[:20])  # no free candidate: the best one
    clearance[20, :] = -0.5  # tie among the best: the first
    expected = [int(np.argmax(c > 0)) if (c > 0).any() else int(np.argmax(c)) for c in clearance]
    np.testing.assert_array_equal(choose(jnp.asarray(clearance)), expected)
