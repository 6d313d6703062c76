"""Predator Capture Prey: sensing, capture, rewards and observation against hand-computed cases; the expert."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cashmarl

NOT_SEEN = -5.0


@pytest.fixture(scope="module")
def env():
    return cashmarl.make("predator_capture_prey")


@pytest.fixture(scope="module")
def step_env(env):
    return jax.jit(env.step_env)


@pytest.fixture(scope="module")
def start(env):
    return jax.jit(env.reset)(jax.random.PRNGKey(0))


def test_attributes_and_reset(env, start):
    obs, state = start
    assert env.num_agents == 4 and env.max_steps == 80 and env.num_prey == 6
    assert env.observation_space("agent_0").shape == (16,)
    prey = np.asarray(state.prey)
    assert prey.shape == (6, 2) and np.all(prey[:, 0] >= 0.5 - 1e-6) and len({tuple(p) for p in prey.tolist()}) == 6
    assert np.all(np.asarray(state.poses[:, 0]) <= -0.5 + 1e-6)
    caps = np.asarray(state.capabilities, np.float64).round(3)
    assert set(caps[:2, 0]) <= {0.2, 0.25, 0.3, 0.35, 0.4} and np.all(caps[:2, 1] == 0)
    assert set(caps[2:, 1]) <= {0.1, 0.125, 0.15, 0.175, 0.2} and np.all(caps[2:, 0] == 0)
    # nothing in sensing range at the start: every prey entry is (-5, -5)
    for agent in env.agents:
        np.testing.assert_array_equal(obs[agent][2::4], NOT_SEEN)


def _placed(state, poses, prey, capabilities):
    return state.replace(poses=jnp.asarray(poses, jnp.float32), prey=jnp.asarray(prey, jnp.float32),
                         capabilities=jnp.asarray(capabilities, jnp.float32))


def test_sense_then_capture_hand_computed(env, start, step_env):
    _, state = start
    # predator 0 next to prey 0, capture robot 2 next to it too; prey 1 far away from everyone
    poses = [[0.3, 0.0, 0.0], [-1.4, 0.6, 0.0], [0.5, -0.1, 0.0], [-1.4, -0.6, 0.0]]
    prey = [[0.5, 0.0], [1.3, 0.7], [1.3, -0.7], [0.9, 0.7], [0.9, -0.7], [1.1, 0.0]]
    caps = [[0.4, 0.0], [0.3, 0.0], [0.0, 0.2], [0.0, 0.1]]
    state = _placed(state, poses, prey, caps)
    # step 1: everyone stays; robot 2 chose the capture action but prey 0 is only sensed in this step,
    # which is enough (sensed "now or earlier"): +1 sense +5 capture -0.05
    obs, after, rewards, _, info = step_env(jax.random.PRNGKey(0), state, jnp.array([4, 4, 4, 4]))
    np.testing.assert_array_equal(after.sensed, [True, False, False, False, False, False])
    np.testing.assert_array_equal(after.captured, [True, False, False, False, False, False])
    assert float(rewards["agent_0"]) == pytest.approx(1 + 5 - 0.05)
    assert float(info["prey_captured"]) == pytest.approx(1 / 6) and not bool(info["success"])


def test_capture_needs_the_no_op_and_a_sensed_prey(env, start, step_env):
    _, state = start
    poses = [[-1.4, 0.0, 0.0], [-1.4, 0.6, 0.0], [0.5, -0.1, 0.0], [-1.4, -0.6, 0.0]]
    prey = [[0.5, 0.0], [1.3, 0.7], [1.3, -0.7], [0.9, 0.7], [0.9, -0.7], [1.1, 0.0]]
    caps = [[0.4, 0.0], [0.3, 0.0], [0.0, 0.2], [0.0, 0.1]]
    state = _placed(state, poses, prey, caps)
    # not sensed: the capture robot's no-op does nothing
    _, after, rewards, _, _ = step_env(jax.random.PRNGKey(0), state, jnp.array([4, 4, 4, 4]))
    assert not bool(after.captured.any()) and float(rewards["agent_0"]) == pytest.approx(-0.05)
    # sensed earlier, capture robot in range but moving (action 0): no capture
    sensed = state.replace(sensed=state.sensed.at[0].set(True))
    _, after, rewards, _, _ = step_env(jax.random.PRNGKey(0), sensed, jnp.array([4, 4, 1, 4]))
    assert not bool(after.captured[0]) and float(rewards["agent_0"]) == pytest.approx(-0.05)


def test_observation_blocks(env, start, step_env):
    _, state = start
    # predator 0 at (0.6, 0) senses prey 0 (0.1 away) and prey 5 (0.2 away) -> reports the closest, prey 0
    poses = [[0.6, 0.0, 0.0], [-1.4, 0.6, 0.0], [-1.0, 0.0, 0.0], [-1.4, -0.6, 0.0]]
    prey = [[0.7, 0.0], [1.3, 0.7], [1.3, -0.7], [0.9, 0.7], [0.9, -0.7], [0.6, 0.2]]
    state = _placed(state, poses, prey, [[0.3, 0.0], [0.3, 0.0], [0.0, 0.2], [0.0, 0.1]])
    obs = jax.jit(env.get_obs)(state)
    np.testing.assert_allclose(obs["agent_0"][:4], [0.6, 0.0, 0.7, 0.0], atol=1e-6)
    # robot 3's observation: own block, then robots 0, 1, 2 (cyclic from 3) -> robot 0's block second
    np.testing.assert_allclose(obs["agent_3"][:4], [-1.4, -0.6, NOT_SEEN, NOT_SEEN], atol=1e-6)
    np.testing.assert_allclose(obs["agent_3"][4:8], [0.6, 0.0, 0.7, 0.0], atol=1e-6)
    # a captured prey is not reported: the next closest in range is
    captured = state.replace(captured=state.captured.at[0].set(True))
    np.testing.assert_allclose(jax.jit(env.get_obs)(captured)["agent_0"][:4], [0.6, 0.0, 0.6, 0.2], atol=1e-6)


def test_deployment_teams_and_twelve_robot_variant():
    deployment = cashmarl.make("predator_capture_prey", teams="deployment")
    np.testing.assert_allclose(deployment.teams.teams[3], [[0.4, 0], [0.4, 0], [0, 0.2], [0, 0.2]])
    big = cashmarl.make("predator_capture_prey", num_agents=12, neighbours=3)
    assert big.num_prey == 12 and big.observation_space("agent_0").shape == (16,)
    obs, state = jax.jit(big.reset)(jax.random.PRNGKey(0))
    assert state.prey.shape == (12, 2) and len({tuple(p) for p in np.asarray(state.poses[:, :2]).tolist()}) == 12
    assert big.global_state_dim == 12 * (16 + 2 + 6)


def test_expert_captures_most_prey(env):
    expert = cashmarl.expert_policy("predator_capture_prey")

    def episode(key):
        _, state = env.reset(key)

        def one_step(state, key):
            _, state, rewards, _, info = env.step_env(key, state, expert(key, state))
            return state, (rewards["agent_0"], info)

        _, (rewards, info) = jax.lax.scan(one_step, state, jax.random.split(key, env.max_steps))
        return rewards.sum(), jax.tree.map(lambda x: x[-1], info)

    returns, info = jax.jit(jax.vmap(episode))(jax.random.split(jax.random.PRNGKey(0), 8))
    assert float(info["prey_sensed"].mean()) > 0.9 and float(info["prey_captured"].mean()) > 0.75
    # every captured prey was sensed: return = 6 * (sensed + 5 captured) - 0.05 * steps, when nothing collided
    clean = np.asarray(info["collision"] + info["boundary"]) == 0
    expected = 6 * (np.asarray(info["prey_sensed"]) + 5 * np.asarray(info["prey_captured"])) - 0.05 * np.asarray(
        info["makespan"])
    np.testing.assert_allclose(np.asarray(returns)[clean], expected[clean], atol=1e-3)


def test_render_frames(env, start):
    from cashmarl.evaluation.render import EpisodeRecord, render_episode

    _, state = start
    states = jax.device_get(jax.tree.map(lambda x: jnp.stack([x, x]), state.replace(sensed=state.sensed.at[1].set(True))))
    frames = render_episode(env, EpisodeRecord(states, np.array([0.95]), np.array([False])), dpi=40)
    assert len(frames) == 2 and frames[1].size[1] > 100
