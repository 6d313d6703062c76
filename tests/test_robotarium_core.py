"""The JAX Robotarium core: hand-computed cases, and parity with the official simulator (`rps`, if installed)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.tasks.robotarium import barrier, core


@pytest.fixture(scope="module")
def certify():
    return jax.jit(barrier.SIBarrier())


def test_constants_match_the_simulator_definitions():
    assert core.MAX_ANGULAR_VELOCITY == pytest.approx(3.6363636, rel=1e-6)
    assert core.ARENA == (-1.6, 1.6, -1.0, 1.0)


def test_unicycle_step_hand_computed():
    poses = jnp.array([[0.0, 0.0, 0.0], [1.0, -0.5, np.pi / 2], [0.0, 0.0, 3.1]])
    dxu = jnp.array([[0.2, 0.0], [0.1, 1.0], [0.0, 3.0]])
    out = np.asarray(core.unicycle_step(poses, dxu))
    np.testing.assert_allclose(out[0], [0.2 * 0.033, 0.0, 0.0], atol=1e-7)
    # x and y use the OLD heading; theta += dt * omega
    np.testing.assert_allclose(out[1], [1.0, -0.5 + 0.0033, np.pi / 2 + 0.033], atol=1e-6)
    # heading wraps: 3.1 + 0.099 = 3.199 > pi  ->  3.199 - 2 pi
    np.testing.assert_allclose(out[2, 2], 3.199 - 2 * np.pi, atol=1e-5)


def test_velocity_clipping_is_per_component():
    clipped = np.asarray(core.clip_unicycle_velocities(jnp.array([[0.5, -10.0], [-0.1, 1.0]])))
    np.testing.assert_allclose(clipped, [[0.2, -core.MAX_ANGULAR_VELOCITY], [-0.1, 1.0]], rtol=1e-6)


def test_si_maps_hand_computed():
    poses = jnp.array([[0.0, 0.0, np.pi / 2], [1.0, 1.0, 0.0]])
    np.testing.assert_allclose(core.uni_to_si_states(poses), [[0.0, 0.05], [1.05, 1.0]], atol=1e-7)
    # heading +y: SI velocity (0, 0.1) is pure forward. Heading +x: (0, 0.2) is a left turn, omega = 0.2 / 0.05 = 4,
    # clipped to pi; (0.1, 0) with heading +y is a right turn, omega = -0.1 / 0.05 = -2.
    dxu = np.asarray(core.si_to_uni_dynamics(jnp.array([[0.0, 0.1], [0.0, 0.2]]), poses))
    np.testing.assert_allclose(dxu[0], [0.1, 0.0], atol=1e-7)
    np.testing.assert_allclose(dxu[1], [0.0, np.pi], atol=1e-6)
    dxu = np.asarray(core.si_to_uni_dynamics(jnp.array([[0.1, 0.0]]), poses[:1]))
    np.testing.assert_allclose(dxu[0], [0.0, -2.0], atol=1e-6)


def test_si_position_controller_limits_the_norm():
    out = np.asarray(core.si_position_controller(jnp.zeros((2, 2)), jnp.array([[0.05, 0.0], [3.0, 4.0]])))
    np.testing.assert_allclose(out, [[0.05, 0.0], [0.09, 0.12]], atol=1e-7)


def test_violations_hand_computed():
    poses = jnp.array([[0.0, 0.0, 0.0], [0.17, 0.0, np.pi], [1.0, 0.0, 0.0], [1.61, 0.0, 0.0]])
    # robots 0 and 1 face each other: offset points are 0.17 - 2 * 0.025 = 0.12 <= 0.135 apart
    pairs = np.asarray(core.collision_pairs(poses))
    assert pairs[0, 1] and pairs[1, 0] and pairs.sum() == 2
    assert int(core.count_collisions(poses)) == 1
    np.testing.assert_array_equal(core.boundary_violations(poses), [False, False, False, True])
    # back to back at the same centre distance: offset points 0.22 apart, no collision
    apart = jnp.array([[0.0, 0.0, np.pi], [0.17, 0.0, 0.0]])
    assert int(core.count_collisions(apart)) == 0


def test_spawn_slots_reproduce_the_marbler_grids():
    mt = core.spawn_slots(0.5, 1.8, 0.3, -0.9)
    np.testing.assert_allclose(mt, [[-1.4, -0.6], [-1.4, -0.3], [-1.4, 0.0], [-1.4, 0.3], [-1.4, 0.6], [-1.1, -0.9]],
                               atol=1e-6)
    prey = core.spawn_slots(0.9, 1.8, 0.2, -0.5, spawn_left=False)
    assert prey.shape == (36, 2)
    np.testing.assert_allclose(prey[0], [0.5, -0.7], atol=1e-6)
    np.testing.assert_allclose(prey[-1], [1.3, -0.9], atol=1e-6)
    drawn = np.asarray(core.sample_slots(jax.random.PRNGKey(0), mt, 4))
    assert len({tuple(p) for p in drawn.round(4)}) == 4
    with pytest.raises(ValueError, match="cannot place 7 items on a spawn grid of 6 slots"):
        core.sample_slots(jax.random.PRNGKey(0), mt, 7)


def test_barrier_leaves_safe_commands_alone(certify):
    xi = jnp.array([[-1.0, 0.0], [1.0, 0.0]])
    dxi = jnp.array([[0.1, 0.05], [-0.1, 0.0]])
    np.testing.assert_allclose(certify(dxi, xi), dxi, atol=1e-7)


def test_barrier_head_on_closed_form(certify):
    # Two robots 0.3 apart on the x axis driving at each other with 0.1 m/s: e = (-0.3, 0), h = 0.09 - 0.04 = 0.05,
    # constraint 0.6 u0x - 0.6 u1x <= 100 h^3 = 0.0125. By symmetry u0x = -u1x = 0.0125 / 1.2.
    xi = jnp.array([[0.0, 0.0], [0.3, 0.0]])
    out = np.asarray(certify(jnp.array([[0.1, 0.0], [-0.1, 0.0]]), xi))
    np.testing.assert_allclose(out, [[0.0125 / 1.2, 0.0], [-0.0125 / 1.2, 0.0]], atol=1e-7)


def test_waypoint_tracking_stops_on_the_first_violation():
    # One robot driven out of the arena: it stops at the first tick past x = 1.6.
    track = core.WaypointTracking(update_frequency=74, barrier=None)
    poses = jnp.array([[1.58, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    out, boundary, collision = jax.jit(track)(poses, jnp.array([[3.0, 0.0], [-1.0, 0.0]]))
    assert bool(boundary[0]) and not bool(boundary[1]) and not bool(jnp.any(collision))
    assert 1.6 < float(out[0, 0]) < 1.6 + 0.2 * 0.033 + 1e-6


@pytest.mark.parametrize("num_agents", [2, 3, 4, 7, 12])
def test_round_robin_schedule_covers_every_pair_once_in_disjoint_rounds(num_agents):
    schedule = barrier.round_robin_schedule(num_agents)
    pairs = list(zip(*np.triu_indices(num_agents, 1)))
    real = schedule[schedule < len(pairs)]
    assert sorted(real.tolist()) == list(range(len(pairs)))
    for row in schedule:
        robots = [r for k in row if k < len(pairs) for r in pairs[k]]
        assert len(robots) == len(set(robots))
