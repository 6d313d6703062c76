"""Online capability changes (Failure, Battery Drain) as a wrapper around any task."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cashmarl
from cashmarl.tasks.capability_changes import CapabilityChange, WithCapabilityChange, paper_change

TEAM = jnp.array([[0.4, 0.8], [1.0, 0.2], [0.3, 0.3], [0.6, 0.0]], jnp.float32)


@pytest.fixture(scope="module")
def mining():
    return cashmarl.make("mining")


def _run(env, steps, key=0):
    _, state = env.reset_to_team(jax.random.PRNGKey(0), TEAM)
    step = jax.jit(env.step_env)
    history = [np.asarray(state.capabilities)]
    for t in range(steps):
        obs, state, _, _, _ = step(jax.random.PRNGKey(1000 * key + t), state, jnp.zeros(4, jnp.int32))
        history.append(np.asarray(state.capabilities))
    return np.stack(history), state


def test_battery_drain_decays_the_listed_capability_every_step(mining):
    env = WithCapabilityChange(mining, CapabilityChange("battery_drain", ("lumber_capacity",), 0.9))
    history, state = _run(env, 4)
    np.testing.assert_allclose(history[:, :, 1], np.asarray(TEAM)[None, :, 1] * 0.9 ** np.arange(5)[:, None], rtol=1e-6)
    np.testing.assert_array_equal(history[:, :, 0], np.broadcast_to(np.asarray(TEAM)[:, 0], (5, 4)))
    # the policy sees the capability it has now (no one-step lag)
    inputs = env.policy_inputs(state)
    np.testing.assert_array_equal(inputs.capabilities, state.capabilities)


def test_failure_hits_one_robot_once_after_the_given_step(mining):
    env = WithCapabilityChange(mining, CapabilityChange("failure", ("concrete_capacity", "lumber_capacity"), 0.25,
                                                        at_step=2))
    hit_robots = set()
    for key in range(6):
        history, _ = _run(env, 4, key)
        np.testing.assert_array_equal(history[1], TEAM)
        np.testing.assert_array_equal(history[2], history[3])  # nothing after the failure step
        changed = np.flatnonzero(np.any(history[2] != history[1], axis=1))
        assert len(changed) == 1  # every robot of TEAM has a non-zero capability, so the hit one changes
        expected = np.asarray(TEAM).copy()
        expected[changed[0]] *= 0.25
        np.testing.assert_allclose(history[2], expected, rtol=1e-6)
        hit_robots.add(int(changed[0]))
    assert len(hit_robots) > 1  # the robot is drawn, not fixed


def test_paper_changes_and_validation(mining):
    mt = cashmarl.make("material_transport")
    assert paper_change(mt, "failure") == CapabilityChange("failure", ("speed",), 0.25)
    assert WithCapabilityChange(mt, paper_change(mt, "failure")).at_step == 35
    pcp = cashmarl.make("predator_capture_prey")
    assert paper_change(pcp, "battery_drain") == CapabilityChange(
        "battery_drain", ("sensing_radius", "capture_radius"), 0.999)
    with pytest.raises(ValueError, match="task 'mining' declares no degradable_capabilities"):
        paper_change(mining, "failure")
    with pytest.raises(ValueError, match="unknown capability change 'meltdown'; allowed: failure, battery_drain"):
        CapabilityChange("meltdown", ("speed",), 0.5)
    with pytest.raises(ValueError, match="capability 'speed' is not one of mining's"):
        WithCapabilityChange(mining, CapabilityChange("battery_drain", ("speed",), 0.5))


def test_step_auto_resets_to_a_fresh_team(mining):
    env = WithCapabilityChange(mining, CapabilityChange("battery_drain", ("lumber_capacity",), 0.5))
    _, state = env.reset_to_team(jax.random.PRNGKey(0), TEAM)
    step = jax.jit(env.step)
    for t in range(env.max_steps):
        _, state, _, dones, _ = step(jax.random.PRNGKey(t), state, jnp.zeros(4, jnp.int32))
    assert bool(dones["__all__"]) and int(state.step) == 0
    drawn = np.asarray(state.capabilities)
    assert np.abs(drawn).max() > 0 and not np.allclose(drawn[:, 1], np.asarray(TEAM)[:, 1] * 0.5 ** 50)
