"""The task contract of docs/architecture.md, checked on both tasks (shapes, dtypes, jit/vmap, auto-reset)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cashmarl
from cashmarl.tasks import Box, Discrete, PolicyInputs
from cashmarl.tasks.teams import builtin_teams

TASKS = {"firefighting": (3, 14, 60), "mining": (4, 20, 112)}  # N, D_task, global-state dim


class Compiled:
    """Jitted entry points of one env, compiled once per module (compile time dominates these tests)."""

    def __init__(self, env):
        self.reset = jax.jit(env.reset)
        self.reset_to_team = jax.jit(env.reset_to_team)
        self.step_v = jax.jit(jax.vmap(env.step))
        self.step_env_v = jax.jit(jax.vmap(env.step_env))
        self.reset_v = jax.jit(jax.vmap(env.reset))
        self.views = jax.jit(lambda s: (env.get_obs(s), env.policy_inputs(s), env.global_state(s)))


@pytest.fixture(scope="module", params=list(TASKS))
def task(request):
    """(name, env, compiled functions) shared by the tests of one task."""
    env = cashmarl.make(request.param)
    return request.param, env, Compiled(env)


def test_attributes_and_spaces(task):
    name, env, _ = task
    num_agents, obs_dim, _ = TASKS[name]
    assert env.name == name and env.num_agents == num_agents
    assert env.agents == [f"agent_{i}" for i in range(num_agents)]
    assert env.num_capabilities == len(env.capability_names) == 2
    assert env.num_teammates_observed == num_agents - 1
    assert env.max_steps == 50 and env.num_actions == 5
    space = env.observation_space("agent_0")
    assert isinstance(space, Box) and space.shape == (obs_dim,)
    assert isinstance(env.action_space("agent_1"), Discrete) and env.action_space("agent_1").n == 5


def test_reset_shapes_dtypes_and_determinism(task):
    name, env, fn = task
    num_agents, obs_dim, state_dim = TASKS[name]
    obs, state = fn.reset(jax.random.PRNGKey(3))
    obs_again, _ = fn.reset(jax.random.PRNGKey(3))
    obs_other, _ = fn.reset(jax.random.PRNGKey(4))
    assert set(obs) == set(env.agents)
    for agent in env.agents:
        assert obs[agent].shape == (obs_dim,) and obs[agent].dtype == jnp.float32
        assert bool(env.observation_space(agent).contains(obs[agent]))
        np.testing.assert_array_equal(obs[agent], obs_again[agent])
    assert any(not np.array_equal(obs[a], obs_other[a]) for a in env.agents)
    assert state.capabilities.shape == (num_agents, 2) and state.step.dtype == jnp.int32
    assert fn.views(state)[2].shape == (state_dim,) == (env.global_state_dim,)


def test_policy_inputs_match_observation_and_cyclic_order(task):
    name, env, fn = task
    num_agents, obs_dim, _ = TASKS[name]
    _, state = fn.reset(jax.random.PRNGKey(0))
    # spread the robots so that relative positions are distinct
    state = state.replace(agent_pos=jnp.asarray(np.random.default_rng(1).normal(size=(num_agents, 2)), jnp.float32))
    obs, inputs, global_state = fn.views(state)
    assert isinstance(inputs, PolicyInputs)
    assert inputs.observation.shape == (num_agents, obs_dim)
    assert inputs.teammate_capabilities.shape == (num_agents, num_agents - 1, 2)
    pos, caps = np.asarray(state.agent_pos), np.asarray(state.capabilities)
    for i, agent in enumerate(env.agents):
        np.testing.assert_array_equal(inputs.observation[i], obs[agent])
        np.testing.assert_array_equal(obs[agent][:2], pos[i])
        for j in range(num_agents - 1):
            mate = (i + 1 + j) % num_agents
            np.testing.assert_allclose(obs[agent][2 + 2 * j: 4 + 2 * j], pos[mate] - pos[i], rtol=1e-6)
            np.testing.assert_array_equal(inputs.teammate_capabilities[i, j], caps[mate])
        np.testing.assert_array_equal(inputs.capabilities[i], caps[i])
    # global state = per-agent [obs, own caps, teammate caps]
    expected = np.concatenate(
        [np.concatenate([inputs.observation[i], caps[i], np.asarray(inputs.teammate_capabilities[i]).ravel()])
         for i in range(num_agents)]
    )
    np.testing.assert_array_equal(global_state, expected)


def test_episode_is_fifty_steps_with_auto_reset_and_terminal_info(task):
    name, env, fn = task
    num_envs = 2
    step = fn.step_v
    _, states = fn.reset_v(jax.random.split(jax.random.PRNGKey(0), num_envs))
    actions = {a: jnp.full((num_envs,), 2, jnp.int32) for a in env.agents}  # everyone pushes +x
    done_steps = []
    for t in range(1, 51):
        keys = jax.random.split(jax.random.PRNGKey(t), num_envs)
        previous = states
        obs, states, rewards, dones, info = step(keys, states, actions)
        assert set(dones) == set(env.agents) | {"__all__"}
        assert rewards["agent_0"].shape == (num_envs,) and info["success"].shape == (num_envs,)
        assert info["success"].dtype == jnp.bool_
        if bool(dones["__all__"][0]):
            done_steps.append(t)
    assert done_steps == [50]
    # auto-reset: the returned state is a fresh episode at the origin
    np.testing.assert_array_equal(states.step, [0, 0])
    np.testing.assert_array_equal(states.agent_pos, np.zeros_like(states.agent_pos))
    np.testing.assert_array_equal(obs["agent_0"][:, :2], np.zeros((num_envs, 2)))
    # the info of the terminal step describes the terminal (pre-reset) state
    # (step splits its key into a step key and a reset key; the dynamics do not use the key)
    _, terminal, _, _, terminal_info = fn.step_env_v(keys, previous, actions)
    for key in terminal_info:
        np.testing.assert_array_equal(info[key], terminal_info[key])
    assert float(jnp.abs(terminal.agent_pos).max()) > 1.0  # the terminal state had moved away


def test_reference_episode_end_is_51_steps():
    env = cashmarl.make("mining", reference_episode_end=True)
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    step = jax.jit(env.step)
    actions = {a: 0 for a in env.agents}
    dones = []
    for t in range(51):
        _, state, _, done, _ = step(jax.random.PRNGKey(t), state, actions)
        dones.append(bool(done["__all__"]))
    assert dones.index(True) == 50 and sum(dones) == 1


def test_reset_to_team_uses_the_given_team(task):
    name, env, fn = task
    num_agents = TASKS[name][0]
    team = jnp.arange(num_agents * 2, dtype=jnp.float32).reshape(num_agents, 2) / 10
    _, state = fn.reset_to_team(jax.random.PRNGKey(0), team)
    np.testing.assert_array_equal(state.capabilities, team)
    with pytest.raises(AssertionError):
        env.reset_to_team(jax.random.PRNGKey(0), team[:-1])


def test_reset_draws_teams_from_the_team_set():
    env = cashmarl.make("mining", teams="test")
    table = np.asarray(builtin_teams("mining", "test").teams, np.float32)
    _, states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 64))
    drawn = np.asarray(states.capabilities)
    matches = [(np.abs(table - team[None]).max(axis=(1, 2)) < 1e-7).any() for team in drawn]
    assert all(matches)
    assert len({team.tobytes() for team in drawn}) > 5  # several different teams


def test_obs_with_capabilities_appends_reference_layout():
    env = cashmarl.make("firefighting", obs_with_capabilities=True)
    obs, state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    caps = np.asarray(state.capabilities)
    assert env.observation_space("agent_0").shape == (20,)  # the reference's 20 dims
    for i, agent in enumerate(env.agents):
        np.testing.assert_array_equal(obs[agent][14:16], caps[i])
        np.testing.assert_array_equal(obs[agent][16:], np.concatenate([caps[(i + 1) % 3], caps[(i + 2) % 3]]))
    # policy inputs still carry the task observation only
    assert jax.eval_shape(env.policy_inputs, state).observation.shape == (3, 14)


def test_actions_may_be_an_array_or_dict():
    env = cashmarl.make("firefighting")
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    key = jax.random.PRNGKey(1)
    step_env = jax.jit(env.step_env)
    from_dict = step_env(key, state, {"agent_0": 1, "agent_1": 2, "agent_2": 3})[1]
    from_array = step_env(key, state, jnp.array([1, 2, 3]))[1]
    np.testing.assert_array_equal(from_dict.agent_vel, from_array.agent_vel)
    with pytest.raises(ValueError, match="agent_2"):
        jax.eval_shape(env.step_env, key, state, {"agent_0": 1, "agent_1": 2})


def test_make_rejects_bad_input():
    with pytest.raises(ValueError, match="unknown task 'soccer'"):
        cashmarl.make("soccer")
    with pytest.raises(ValueError, match="unknown option 'num_firez'"):
        cashmarl.make("firefighting", num_firez=3)
    with pytest.raises(ValueError, match="neighbours"):
        cashmarl.make("mining", neighbours=4)
    with pytest.raises(ValueError, match="success_threshold"):
        cashmarl.make("firefighting", success_threshold="maybe")
    with pytest.raises(ValueError):
        cashmarl.make("firefighting", teams=builtin_teams("mining", "train"))
    with pytest.raises(ValueError, match="num_agents"):
        cashmarl.make("mining", teams=builtin_teams("mining", "train"), num_agents=12)


def test_spaces():
    discrete = Discrete(5)
    samples = jax.jit(jax.vmap(discrete.sample))(jax.random.split(jax.random.PRNGKey(0), 200))
    assert samples.dtype == jnp.int32 and set(np.asarray(samples).tolist()) == {0, 1, 2, 3, 4}
    assert bool(discrete.contains(4)) and not bool(discrete.contains(5)) and not bool(discrete.contains(-1))
    box = Box(-1.0, 2.0, (3,))
    x = jax.jit(box.sample)(jax.random.PRNGKey(0))
    assert x.shape == (3,) and bool(box.contains(x))
    assert not bool(box.contains(jnp.array([0.0, 0.0, 2.5]))) and not bool(box.contains(jnp.zeros(4)))
    with pytest.raises(ValueError):
        Discrete(0)
    with pytest.raises(ValueError):
        Box(1.0, 0.0, (2,))
