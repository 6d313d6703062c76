"""Material Transport: rules against hand-computed cases, the episode contract, team files and the expert."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cashmarl
from cashmarl.tasks.capability_sets import CapabilitySets
from cashmarl.tasks.robotarium.material_transport import MaterialTransport


@pytest.fixture(scope="module")
def env():
    return cashmarl.make("material_transport")


@pytest.fixture(scope="module")
def step_env(env):
    return jax.jit(env.step_env)


@pytest.fixture(scope="module")
def start(env):
    return jax.jit(env.reset)(jax.random.PRNGKey(0))


def test_attributes_observation_layout_and_reset(env, start):
    obs, state = start
    assert env.num_agents == 4 and env.max_steps == 70 and env.capability_names == ("speed", "capacity")
    assert env.observation_space("agent_0").shape == (10,) and env.global_state_dim == 4 * (10 + 2 + 6)
    pos = np.asarray(state.poses[:, :2])
    # MARBLER's six spawn slots, facing +x
    slots = {(-1.4, -0.6), (-1.4, -0.3), (-1.4, 0.0), (-1.4, 0.3), (-1.4, 0.6), (-1.1, -0.9)}
    assert {tuple(p) for p in pos.astype(np.float64).round(6).tolist()} <= slots and np.all(np.asarray(state.poses[:, 2]) == 0)
    for i, agent in enumerate(env.agents):
        np.testing.assert_allclose(obs[agent][:2], pos[i])
        np.testing.assert_allclose(obs[agent][2:4], pos[(i + 1) % 4] - pos[i], atol=1e-6)
        np.testing.assert_array_equal(obs[agent][8:], state.zone_load)
    zone_load = np.asarray(state.zone_load)
    assert np.all(zone_load == np.trunc(zone_load)) and 30 < zone_load[0] < 120 and 0 <= zone_load[1] < 40
    # capabilities come from the paper's sets: robots 0-1 fast, 2-3 slow
    caps = np.asarray(state.capabilities, np.float64).round(3)
    assert set(caps[:2, 0]) <= {0.4, 0.45, 0.5, 0.55, 0.6} and set(caps[:2, 1]) <= {4, 6, 8, 10, 12}
    assert set(caps[2:, 0]) <= {0.1, 0.15, 0.2, 0.25, 0.3} and set(caps[2:, 1]) <= {14, 16, 18, 20, 22}


def test_exchange_is_sequential_in_robot_order(env):
    # robots 0 and 1 both in zone 2 with 5 units left: robot 0 (capacity 4) takes 4, robot 1 (capacity 10) the
    # last 1; robot 2 unloads 12 in the drop-off; robot 3 in zone 1 takes min(20, 30) = 20.
    positions = jnp.array([[1.2, 0.0], [1.3, 0.5], [-1.2, 0.0], [0.1, 0.1]])
    payload = jnp.array([0.0, 0.0, 12.0, 0.0])
    capacity = jnp.array([4.0, 10.0, 18.0, 20.0])
    new_payload, zone_load, reward = env.exchange(positions, payload, jnp.array([30.0, 5.0]), capacity)
    np.testing.assert_array_equal(new_payload, [4.0, 1.0, 0.0, 20.0])
    np.testing.assert_array_equal(zone_load, [10.0, 0.0])
    assert float(reward) == pytest.approx(0.025 * (4 + 1 + 20) + 0.075 * 12)
    # a loaded robot in a loading zone keeps its load; an empty robot in the drop-off does nothing
    new_payload, zone_load, reward = env.exchange(jnp.array([[1.2, 0.0], [-1.3, 0.0], [0.0, 0.0], [0.0, 0.9]]),
                                                  jnp.array([3.0, 0.0, 0.0, 0.0]), jnp.array([1.0, 0.0]), capacity)
    np.testing.assert_array_equal(new_payload, [3.0, 0.0, 1.0, 0.0])
    np.testing.assert_array_equal(zone_load, [0.0, 0.0])
    assert float(reward) == pytest.approx(0.025)


def test_step_moves_by_the_speed_waypoint_and_pays_the_time_penalty(env, start, step_env):
    _, state = start
    state = state.replace(poses=jnp.array([[-1.4, -0.6, 0], [-1.4, 0.0, 0], [-1.4, 0.6, 0], [-0.5, 0.5, 0]], jnp.float32),
                          capabilities=jnp.array([[0.6, 4], [0.1, 20], [0.5, 10], [0.2, 14]], jnp.float32))
    _, after, rewards, dones, info = step_env(jax.random.PRNGKey(1), state, jnp.array([1, 1, 4, 3]))
    moved = np.asarray(after.poses[:, :2] - state.poses[:, :2])
    # aligned robots: a 0.6 m waypoint saturates at 0.15 m/s x 2.44 s; 0.1 m stops ~5 cm short (0.048 m)
    np.testing.assert_allclose(moved[0], [0.366, 0.0], atol=2e-3)
    np.testing.assert_allclose(moved[1], [0.048, 0.0], atol=2e-3)
    # no-op: the goal is the centre, so the controller pulls the point 5 cm ahead back onto it: the robot reverses
    np.testing.assert_allclose(moved[2], [-0.048, 0.0], atol=2e-3)
    assert moved[3, 1] > 0.05  # down = +y, turning first
    assert all(float(r) == pytest.approx(-0.1) for r in rewards.values())
    assert int(after.step) == 1 and not bool(dones["__all__"]) and float(info["makespan"]) == 70


def test_collision_ends_the_episode_with_the_penalty_then_absorbs(env, start, step_env):
    _, state = start
    # robots 0 and 1 head on, 0.2 m apart, without a barrier they would collide; with it they must not
    head_on = jnp.array([[-0.8, 0.0, 0.0], [-0.6, 0.0, np.pi], [-1.4, 0.6, 0], [-1.4, -0.6, 0]], jnp.float32)
    state = state.replace(poses=head_on)
    unsafe = MaterialTransport(barrier=None)
    step_unsafe = jax.jit(unsafe.step_env)
    _, crashed, rewards, _, info = step_unsafe(jax.random.PRNGKey(0), state, jnp.array([1, 0, 4, 4]))
    assert float(rewards["agent_3"]) == -6.0 and bool(crashed.terminated)
    assert float(info["collision"]) == 1.0 and float(info["makespan"]) == 1.0
    _, later, rewards, _, info = step_unsafe(jax.random.PRNGKey(0), crashed, jnp.array([0, 1, 1, 1]))
    assert float(rewards["agent_0"]) == 0.0 and int(later.step) == 2
    np.testing.assert_array_equal(later.poses, crashed.poses)
    assert float(info["makespan"]) == 1.0
    _, safe, rewards, _, info = step_env(jax.random.PRNGKey(0), state, jnp.array([1, 0, 4, 4]))
    assert float(rewards["agent_0"]) == pytest.approx(-0.1) and float(info["collision"]) == 0.0


def test_team_files_and_splits():
    test = cashmarl.make("material_transport", teams="test")
    assert isinstance(test.teams, CapabilitySets) and test.teams.split == "test"
    deployment = cashmarl.make("material_transport", teams="deployment")
    assert deployment.teams.teams.shape == (5, 4, 2)
    np.testing.assert_allclose(deployment.teams.teams[0], [[0.4, 6], [0.4, 6], [0.25, 20], [0.25, 20]])
    with pytest.raises(ValueError, match="unknown split 'hard'"):
        MaterialTransport.builtin_team_file("hard")
    with pytest.raises(ValueError, match="robot 1 has unknown class 'medium'; allowed: fast"):
        cashmarl.make("material_transport", teams={"classes": {"fast": {"speed": [0.4], "capacity": [4]}},
                                                  "robots": ["fast", "medium"]})
    with pytest.raises(ValueError, match="class 'fast' speed value -0.4 is not allowed"):
        cashmarl.make("material_transport", teams={"classes": {"fast": {"speed": [-0.4], "capacity": [4]}},
                                                  "robots": ["fast", "fast"]})


def test_capability_sets_sample_uniformly_per_robot_and_capability():
    sets = cashmarl.make("material_transport").teams
    draws = np.asarray(jax.vmap(sets.sample)(jax.random.split(jax.random.PRNGKey(0), 2000)))
    values, counts = np.unique(draws[:, 0, 0].round(3), return_counts=True)
    np.testing.assert_allclose(values, [0.4, 0.45, 0.5, 0.55, 0.6])
    assert counts.min() > 330 and counts.max() < 470  # 400 expected each
    # speed and capacity are independent draws
    assert abs(np.corrcoef(draws[:, 2, 0], draws[:, 2, 1])[0, 1]) < 0.1


def test_expert_finishes_most_episodes_and_rewards_stop_after_the_end(env):
    expert = cashmarl.expert_policy("material_transport")

    def episode(key):
        _, state = env.reset(key)

        def one_step(state, key):
            # `step` (auto-reset): the episode must end exactly on the 70th call
            _, state, rewards, dones, info = env.step(key, state, expert(key, state))
            return state, (rewards["agent_0"], state.terminated, dones["__all__"], info)

        _, (rewards, terminated, dones, info) = jax.lax.scan(one_step, state, jax.random.split(key, env.max_steps))
        return rewards, terminated, dones, jax.tree.map(lambda x: x[-1], info), state.initial_material

    rewards, terminated, dones, info, material = jax.jit(jax.vmap(episode))(
        jax.random.split(jax.random.PRNGKey(0), 8))
    np.testing.assert_array_equal(np.asarray(dones).sum(1), 1)
    assert np.all(np.asarray(dones)[:, -1])
    assert float(info["success"].mean()) >= 0.75
    assert float(info["makespan"].mean()) < 60 and float(info["material_delivered"].mean()) > 0.9
    rewards, terminated = np.asarray(rewards), np.asarray(terminated)
    after_end = np.concatenate([np.zeros((8, 1), bool), terminated[:, :-1]], axis=1)
    assert np.all(rewards[after_end] == 0.0)
    # a solved episode's return: every unit earns 0.025 (load) + 0.075 (unload), and each step costs 0.1
    solved = np.asarray(info["success"]).astype(bool)
    assert solved.any()
    np.testing.assert_allclose(rewards.sum(1)[solved],
                               0.1 * np.asarray(material)[solved] - 0.1 * np.asarray(info["makespan"])[solved],
                               atol=1e-3)


def test_render_frames(env, start):
    from cashmarl.evaluation.render import EpisodeRecord, render_episode

    _, state = start
    states = jax.device_get(jax.tree.map(lambda x: jnp.stack([x, x]), state.replace(payload=state.payload.at[0].set(4))))
    frames = render_episode(env, EpisodeRecord(states, np.array([-0.1]), np.array([False])), dpi=40)
    assert len(frames) == 2 and frames[0].size[0] > 100


def test_capability_sets_file_round_trip_and_errors(tmp_path):
    import json

    path = tmp_path / "sets.json"
    path.write_text(json.dumps({"task": "material_transport", "capabilities": ["speed", "capacity"],
                                "classes": {"any": {"speed": [0.3], "capacity": [5, 7]}}, "robots": ["any"] * 3}))
    sets = MaterialTransport.resolve_teams(str(path))
    assert sets.team_size == 3 and sets.value_sets()[2, 1] == (5, 7)
    team = np.asarray(sets.sample(jax.random.PRNGKey(0)))
    assert np.all(team[:, 0] == np.float32(0.3)) and set(team[:, 1]) <= {5.0, 7.0}
    path.write_text(json.dumps({"task": "predator_capture_prey", "classes": {}, "robots": []}))
    with pytest.raises(ValueError, match="is for task 'predator_capture_prey', not 'material_transport'"):
        MaterialTransport.resolve_teams(str(path))
    with pytest.raises(ValueError, match="unknown field 'pools'"):
        MaterialTransport.resolve_teams({"pools": [], "classes": {}, "robots": []})
    with pytest.raises(ValueError, match="team_size 4 does not match num_agents=12"):
        MaterialTransport.resolve_teams(MaterialTransport.resolve_teams("deployment"), num_agents=12)
