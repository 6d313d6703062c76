"""Parity of the JAX Robotarium core with the official simulator `rps` (skipped when it is not installed)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.tasks.robotarium import barrier, core

rps = pytest.importorskip("rps")
pytest.importorskip("cvxopt")
from rps import robotarium  # noqa: E402



@pytest.fixture(scope="module")
def tight_cvxopt():
    """The reference certificate with cvxopt at tight tolerances (MARBLER's own 1e-2 tolerances are loose)."""
    from cvxopt.solvers import options
    from rps.utilities.barrier_certificates import create_single_integrator_barrier_certificate2

    saved = dict(options)
    options.update(reltol=1e-10, abstol=1e-10, feastol=1e-10, maxiters=200)
    yield create_single_integrator_barrier_certificate2(safety_radius=0.2)
    options.clear()
    options.update(saved)


def test_unicycle_and_si_maps_match_rps():
    from rps.utilities.transformations import create_si_to_uni_mapping

    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(-1.5, 1.5, 8), rng.uniform(-0.9, 0.9, 8), rng.uniform(-np.pi, np.pi, 8)])
    dxi = rng.normal(size=(8, 2)) * 0.2
    si_to_uni, uni_to_si = create_si_to_uni_mapping()
    np.testing.assert_allclose(core.uni_to_si_states(jnp.asarray(poses)), uni_to_si(poses.T).T, atol=1e-6)
    np.testing.assert_allclose(core.si_to_uni_dynamics(jnp.asarray(dxi), jnp.asarray(poses)),
                               si_to_uni(dxi.T.copy(), poses.T).T, atol=1e-5)

    simulator = robotarium.Robotarium(number_of_robots=8, show_figure=False, initial_conditions=poses.T.copy())
    dxu = rng.normal(size=(8, 2)) * np.array([0.3, 5.0])
    ours = jnp.asarray(poses)
    for _ in range(20):
        simulator.get_poses()
        simulator.set_velocities(np.arange(8), dxu.T.copy())
        simulator.step()
        ours = core.unicycle_step(ours, core.clip_unicycle_velocities(jnp.asarray(dxu)))
    np.testing.assert_allclose(ours, simulator.poses.T, atol=1e-5)


def _near_collision_problems(rng, count):
    grid = np.stack(np.meshgrid(np.arange(6), np.arange(4)), -1).reshape(-1, 2)
    for _ in range(count):
        n = int(rng.choice([2, 4, 12]))
        x = grid[rng.permutation(24)[:n]] * rng.uniform(0.17, 0.3) + rng.normal(size=(n, 2)) * 0.01
        yield x, -(x - x.mean(0)) * rng.uniform(0.5, 2) + rng.normal(size=(n, 2)) * 0.05


BARRIER_TOLERANCE = 5e-5  # m/s, max-abs against cvxopt at 1e-10 tolerances


@pytest.fixture(scope="module")
def certify():
    return jax.jit(barrier.SIBarrier())


def test_barrier_matches_rps_on_near_collisions(certify, tight_cvxopt):
    worst = 0.0
    for x, u in _near_collision_problems(np.random.default_rng(1), 40):
        expected = tight_cvxopt(u.T.copy(), x.T.copy()).T
        worst = max(worst, float(np.abs(np.asarray(certify(jnp.asarray(u, jnp.float32), jnp.asarray(x, jnp.float32)))
                                        - expected).max()))
    assert worst < BARRIER_TOLERANCE


def test_barrier_matches_rps_head_on_and_inside_the_unsafe_set(certify, tight_cvxopt):
    # head on at 0.25 m (safe set) and at 0.18 m (h < 0: the 1e6 gain pushes them apart)
    for gap in (0.25, 0.18):
        x = np.array([[0.0, 0.0], [gap, 0.01]])
        u = np.array([[0.15, 0.0], [-0.15, 0.0]])
        expected = tight_cvxopt(u.T.copy(), x.T.copy()).T
        np.testing.assert_allclose(certify(jnp.asarray(u), jnp.asarray(x)), expected, atol=BARRIER_TOLERANCE,
                                   rtol=1e-5)


def test_one_env_step_of_waypoint_tracking_matches_rps(tight_cvxopt):
    """MARBLER's inner loop with the simulator's own controller, barrier and mapping vs `WaypointTracking`."""
    from rps.utilities.controllers import create_si_position_controller
    from rps.utilities.transformations import create_si_to_uni_mapping

    si_to_uni, uni_to_si = create_si_to_uni_mapping()
    controller = create_si_position_controller()
    # four robots in MARBLER's Material Transport spawn column, two of them driven towards each other
    poses = np.array([[-1.4, -0.3, 0.0], [-1.4, 0.0, 0.0], [-1.4, 0.3, 0.0], [-1.1, -0.9, 0.0]])
    goals = np.array([[-1.4, 0.15], [-1.4, -0.15], [-0.9, 0.3], [-1.1, -0.5]])
    simulator = robotarium.Robotarium(number_of_robots=4, show_figure=False, initial_conditions=poses.T.copy())
    for tick in range(74):
        x = simulator.get_poses()
        if tick % 15 == 0:
            xi = uni_to_si(x)
            dxu = si_to_uni(tight_cvxopt(controller(xi, goals.T.copy()), xi), x)
            simulator.set_velocities(np.arange(4), dxu)
        simulator.step()
    track = jax.jit(core.WaypointTracking(update_frequency=74))
    ours, boundary, collision = track(jnp.asarray(poses, jnp.float32), jnp.asarray(goals, jnp.float32))
    np.testing.assert_allclose(ours, simulator.poses.T, atol=1e-4)
    assert not bool(jnp.any(boundary)) and not bool(jnp.any(collision))


def test_boundary_violation_found_at_the_same_tick_as_rps():
    """A robot driven through the right wall: rps flags it when it validates the poses at the start of the next
    tick; we flag it after the tick that crossed, so our frozen pose is the pose rps validated."""
    from rps.utilities.controllers import create_si_position_controller
    from rps.utilities.transformations import create_si_to_uni_mapping

    si_to_uni, uni_to_si = create_si_to_uni_mapping()
    controller = create_si_position_controller()
    poses = np.array([[1.5, 0.0, 0.0], [-1.0, 0.5, np.pi / 2]])
    goals = np.array([[2.5, 0.0], [-1.0, 0.5]])
    simulator = robotarium.Robotarium(number_of_robots=2, show_figure=False, initial_conditions=poses.T.copy())
    history, flagged_at = [poses.copy()], None
    for tick in range(74):
        x = simulator.get_poses()
        if tick % 15 == 0:
            simulator.set_velocities(np.arange(2), si_to_uni(controller(uni_to_si(x), goals.T.copy()), x))
        before = simulator._errors.get("boundary", 0) if simulator._errors else 0
        simulator.step()
        if flagged_at is None and simulator._errors.get("boundary", 0) > before:
            flagged_at = tick  # validated the poses after `tick` ticks
        history.append(simulator.poses.T.copy())
    assert flagged_at is not None
    track = jax.jit(core.WaypointTracking(update_frequency=74, barrier=None))
    ours, boundary, _ = track(jnp.asarray(poses, jnp.float32), jnp.asarray(goals, jnp.float32))
    np.testing.assert_array_equal(boundary, [True, False])
    np.testing.assert_allclose(ours, history[flagged_at], atol=1e-5)
