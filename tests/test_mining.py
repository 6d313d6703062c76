"""Mining: hand-built pickup / drop / quota-term cases, quota clamping, the stuck-load rule, makespan, online
capabilities."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cashmarl
from cashmarl.tasks.mining import LANDMARK_POS, MiningState

CONCRETE_DEPOT, LUMBER_DEPOT, SITE = (tuple(p) for p in LANDMARK_POS)
FAR = (3.0, 3.0)
TEAM = [[0.5, 0.0], [0.0, 0.5], [0.2, 0.3], [0.3, 0.2]]


def make_state(pos, payload=None, quota=(-0.5, -0.5), capabilities=TEAM, makespan=50, step=0):
    pos = jnp.asarray(pos, jnp.float32)
    return MiningState(
        agent_pos=pos,
        agent_vel=jnp.zeros_like(pos),
        payload=jnp.zeros_like(pos) if payload is None else jnp.asarray(payload, jnp.float32),
        quota=jnp.asarray(quota, jnp.float32),
        capabilities=jnp.asarray(capabilities, jnp.float32),
        makespan=jnp.asarray(makespan, jnp.int32),
        step=jnp.asarray(step, jnp.int32),
    )


@pytest.fixture(scope="module")
def step_fns():
    """A jitted no-op step per env variant (robots at rest stay put, so positions are as built)."""
    def build(**options):
        env = cashmarl.make("mining", **options)
        step = jax.jit(env.step_env)
        return lambda state: step(jax.random.PRNGKey(0), state, jnp.zeros(4, jnp.int32))
    return {"default": build(), "reference": build(clamp_quota=False), "unload": build(unload_when_quota_met=True)}


def rewards_of(out):
    return np.array([float(out[2][f"agent_{i}"]) for i in range(4)])


def test_pickup_needs_an_empty_robot_with_capacity(step_fns):
    # robot 0 (concrete 0.5) and robot 1 (concrete 0) at the concrete depot, robot 2 loaded at the depot
    state = make_state([CONCRETE_DEPOT, CONCRETE_DEPOT, CONCRETE_DEPOT, FAR],
                       payload=[[0, 0], [0, 0], [0.2, 0], [0, 0]])
    out = step_fns["default"](state)
    np.testing.assert_allclose(rewards_of(out), [2.5 - 0.1, -0.1, -0.1, -0.1], atol=1e-6)
    np.testing.assert_allclose(out[1].payload, [[0.5, 0], [0, 0], [0.2, 0], [0, 0]])
    # lumber depot: robot 1 (lumber 0.5) loads lumber; the depot edge (distance 0.3) still counts as inside
    edge = (LUMBER_DEPOT[0] + 0.3, LUMBER_DEPOT[1])
    out = step_fns["default"](make_state([FAR, LUMBER_DEPOT, edge, FAR]))
    np.testing.assert_allclose(out[1].payload, [[0, 0], [0, 0.5], [0, 0.3], [0, 0]])
    np.testing.assert_allclose(rewards_of(out), [-0.1, 2.4, 2.4, -0.1], atol=1e-6)


def test_drop_rewards_delivery_and_clamps_quota(step_fns):
    # two robots deliver 0.5 + 0.2 concrete against a remaining 0.6: quota clamped at 0 (known_bugs 10)
    state = make_state([SITE, SITE, FAR, FAR], payload=[[0.5, 0], [0, 0], [0.2, 0], [0, 0]], quota=(-0.6, -0.3))
    state = state.replace(agent_pos=state.agent_pos.at[2].set(jnp.asarray(SITE)))
    out = step_fns["default"](state)
    np.testing.assert_allclose(out[1].quota, [0.0, -0.3], atol=1e-6)
    np.testing.assert_allclose(out[1].payload, np.zeros((4, 2)))
    np.testing.assert_allclose(rewards_of(out), [9.9, -0.1, 9.9, -0.1], atol=1e-5)
    assert not bool(out[4]["success"])
    # the reference lets the quota overshoot for one step
    ref = step_fns["reference"](state)
    np.testing.assert_allclose(ref[1].quota, [0.1, -0.3], atol=1e-6)


def test_quota_term_is_positive_once_both_quotas_are_met(step_fns):
    # lumber already met; this delivery meets concrete: everyone gets -2 * quota_penalty = +0.2
    state = make_state([SITE, FAR, FAR, FAR], payload=[[0.5, 0], [0, 0], [0, 0], [0, 0]], quota=(-0.4, 0.0),
                       step=10)
    out = step_fns["default"](state)
    np.testing.assert_allclose(rewards_of(out), [10.2, 0.2, 0.2, 0.2], atol=1e-5)
    assert bool(out[4]["success"]) and float(out[4]["makespan"]) == 11.0
    # later steps keep the first makespan
    later = step_fns["default"](out[1])
    assert float(later[4]["makespan"]) == 11.0 and bool(later[4]["success"])
    np.testing.assert_allclose(rewards_of(later), [0.2] * 4, atol=1e-6)


def test_makespan_is_max_steps_until_met(step_fns):
    out = step_fns["default"](make_state([FAR] * 4, step=20))
    assert float(out[4]["makespan"]) == 50.0 and not bool(out[4]["success"])


def test_a_load_of_a_met_material_is_stuck_unless_unloading_is_enabled(step_fns):
    state = make_state([SITE, FAR, FAR, FAR], payload=[[0.5, 0], [0, 0], [0, 0], [0, 0]], quota=(0.0, -0.5))
    out = step_fns["default"](state)
    np.testing.assert_allclose(out[1].payload[0], [0.5, 0])  # reference: stuck (known_bugs 11)
    np.testing.assert_allclose(rewards_of(out)[0], -0.1, atol=1e-6)
    out = step_fns["unload"](state)
    np.testing.assert_allclose(out[1].payload[0], [0, 0])
    np.testing.assert_allclose(rewards_of(out)[0], -0.1, atol=1e-6)  # dropping a met material earns nothing


def test_empty_or_incapable_robots_earn_only_the_quota_term(step_fns):
    # an empty robot at the site delivers nothing; a robot with concrete capacity 0 loads nothing
    out = step_fns["default"](make_state([SITE, CONCRETE_DEPOT, FAR, FAR]))
    np.testing.assert_allclose(rewards_of(out), [-0.1, -0.1, -0.1, -0.1], atol=1e-6)  # robot 1: concrete cap 0
    np.testing.assert_allclose(out[1].quota, [-0.5, -0.5])


def test_capability_change_mid_episode(step_fns):
    state = make_state([CONCRETE_DEPOT, FAR, FAR, FAR])
    upgraded = state.replace(capabilities=state.capabilities.at[0].set(jnp.asarray([0.9, 0.1])))
    np.testing.assert_allclose(step_fns["default"](upgraded)[1].payload[0], [0.9, 0.0])
    # a robot whose concrete capacity drops to 0 can no longer pick concrete up
    broken = state.replace(capabilities=state.capabilities.at[0].set(jnp.asarray([0.0, 0.5])))
    out = step_fns["default"](broken)
    np.testing.assert_allclose(out[1].payload[0], [0.0, 0.0])
    assert rewards_of(out)[0] == pytest.approx(-0.1)


def test_quota_scales_with_team_size_and_robots_accelerate_equally():
    env4 = cashmarl.make("mining")
    env12 = cashmarl.make("mining", num_agents=12, neighbours=3)
    assert env4.quota_range == (0.5, 1.0) and env12.quota_range == (1.5, 3.0)
    _, states = jax.jit(jax.vmap(env12.reset))(jax.random.split(jax.random.PRNGKey(0), 300))
    quota = -np.asarray(states.quota)
    assert quota.min() >= 1.5 and quota.max() <= 3.0 and quota.max() - quota.min() > 1.0
    assert env12.observation_space("agent_0").shape == (20,)
    assert env12.global_state_dim == 12 * 28
