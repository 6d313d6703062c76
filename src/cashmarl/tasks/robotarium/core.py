"""The Robotarium simulator in JAX: constants, unicycle dynamics, the single-integrator (SI) <-> unicycle maps,
the SI position controller, violations, spawn grids and the waypoint-tracking inner loop of one env step.

Poses are ``[N, 3]`` ``(x, y, theta)`` and unicycle commands ``[N, 2]`` ``(v, omega)`` (the official simulator
stores the transposes, ``3 x N`` / ``2 x N``). Every function is pure and jit/vmap-able; the ``update_frequency``
simulator ticks of one env step run in ``lax.scan``.

References:
  Pickem et al., "The Robotarium: A remotely accessible swarm robotics research testbed", ICRA 2017 (the
  simulator); docs/robotarium.md states every constant and rule used here.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from cashmarl.tasks.robotarium import barrier as _barrier
from cashmarl.tasks.robotarium.barrier import limit_norm

# ---- the simulator's constants (docs/robotarium.md, "Simulator")
ARENA = (-1.6, 1.6, -1.0, 1.0)  # x_min, x_max, y_min, y_max (m)
TIME_STEP = 0.033  # s per simulator tick
ROBOT_DIAMETER = 0.11
WHEEL_RADIUS = 0.016
BASE_LENGTH = 0.105
MAX_LINEAR_VELOCITY = 0.2  # m/s
MAX_ANGULAR_VELOCITY = 2 * (WHEEL_RADIUS / ROBOT_DIAMETER) * (MAX_LINEAR_VELOCITY / WHEEL_RADIUS)  # 3.636 rad/s
COLLISION_OFFSET = 0.025  # the collision test uses points this far ahead of each centre
COLLISION_DIAMETER = 0.135

# ---- the MARBLER controller ("safe" controller: SI position controller + SI barrier + SI->unicycle map)
PROJECTION_DISTANCE = 0.05
SI_ANGULAR_VELOCITY_LIMIT = np.pi
SI_VELOCITY_LIMIT = 0.15  # the SI position controller's magnitude limit
CONTROL_PERIOD = 15  # ticks between controller/barrier refreshes (the command is held in between)


def clip_unicycle_velocities(dxu: jax.Array) -> jax.Array:
    """The simulator's ``set_velocities``: ``|v| <= 0.2`` and ``|omega| <= 3.636`` per component.

    The simulator version MARBLER pins clips per component and does not threshold wheel speeds.
    """
    return jnp.stack(
        [jnp.clip(dxu[:, 0], -MAX_LINEAR_VELOCITY, MAX_LINEAR_VELOCITY),
         jnp.clip(dxu[:, 1], -MAX_ANGULAR_VELOCITY, MAX_ANGULAR_VELOCITY)],
        axis=-1,
    )


def unicycle_step(poses: jax.Array, dxu: jax.Array, time_step: float = TIME_STEP) -> jax.Array:
    """One explicit-Euler tick of the unicycle model (all terms with the old heading); heading wrapped to (-pi, pi]."""
    x, y, theta = poses[:, 0], poses[:, 1], poses[:, 2]
    v, omega = dxu[:, 0], dxu[:, 1]
    new_theta = theta + time_step * omega
    new_theta = jnp.arctan2(jnp.sin(new_theta), jnp.cos(new_theta))
    return jnp.stack([x + time_step * jnp.cos(theta) * v, y + time_step * jnp.sin(theta) * v, new_theta], axis=-1)


def uni_to_si_states(poses: jax.Array, projection_distance: float = PROJECTION_DISTANCE) -> jax.Array:
    """``[N, 2]`` the SI points: ``projection_distance`` ahead of each centre along its heading."""
    heading = jnp.stack([jnp.cos(poses[:, 2]), jnp.sin(poses[:, 2])], axis=-1)
    return poses[:, :2] + projection_distance * heading


def si_to_uni_dynamics(
    dxi: jax.Array,
    poses: jax.Array,
    projection_distance: float = PROJECTION_DISTANCE,
    angular_velocity_limit: float = SI_ANGULAR_VELOCITY_LIMIT,
) -> jax.Array:
    """Map SI velocities ``[N, 2]`` of the projected points to unicycle commands ``[N, 2]`` (negative v allowed)."""
    cos, sin = jnp.cos(poses[:, 2]), jnp.sin(poses[:, 2])
    v = cos * dxi[:, 0] + sin * dxi[:, 1]
    omega = (-sin * dxi[:, 0] + cos * dxi[:, 1]) / projection_distance
    return jnp.stack([v, jnp.clip(omega, -angular_velocity_limit, angular_velocity_limit)], axis=-1)


def si_position_controller(xi: jax.Array, goals: jax.Array, gain: float = 1.0,
                           velocity_limit: float = SI_VELOCITY_LIMIT) -> jax.Array:
    """Proportional SI controller ``gain * (goal - xi)``, each row limited to norm ``velocity_limit``."""
    return limit_norm(gain * (goals - xi), velocity_limit)


def safe_unicycle_command(poses: jax.Array, goals: jax.Array, barrier: _barrier.SIBarrier | None,
                          multipliers=None):
    """MARBLER's ``set_velocities`` pipeline: SI points -> SI controller -> barrier -> unicycle map -> clip.

    ``goals [N, 2]`` are centre positions that the *projected* points are driven to, so a robot's centre stops
    about ``PROJECTION_DISTANCE`` short of its goal (docs/robotarium.md, "Waypoints").

    Returns ``(dxu [N, 2], multipliers)``: the barrier's final duals, a warm start for the next refresh.
    """
    xi = uni_to_si_states(poses)
    dxi = si_position_controller(xi, goals)
    if barrier is not None:
        dxi, multipliers = barrier.solve(dxi, xi, multipliers)
    return clip_unicycle_velocities(si_to_uni_dynamics(dxi, poses)), multipliers


# ------------------------------------------------------------------------------------------------ violations


def boundary_violations(poses: jax.Array) -> jax.Array:
    """``[N]`` bool: the robot's centre is outside the arena ``[-1.6, 1.6] x [-1, 1]``."""
    x, y = poses[:, 0], poses[:, 1]
    return (x < ARENA[0]) | (x > ARENA[1]) | (y < ARENA[2]) | (y > ARENA[3])


def collision_pairs(poses: jax.Array) -> jax.Array:
    """``[N, N]`` bool, symmetric, false diagonal: the points ``COLLISION_OFFSET`` ahead of the two robots'
    centres are at most ``COLLISION_DIAMETER`` apart."""
    points = uni_to_si_states(poses, COLLISION_OFFSET)
    distance = jnp.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    return (distance <= COLLISION_DIAMETER) & ~jnp.eye(poses.shape[0], dtype=bool)


def count_collisions(poses: jax.Array) -> jax.Array:
    """int32 number of colliding pairs (each pair once)."""
    return (jnp.sum(collision_pairs(poses)) // 2).astype(jnp.int32)


# --------------------------------------------------------------------------------------------- spawn grids


def spawn_slots(width: float, height: float, spacing: float, threshold: float, spawn_left: bool = True) -> np.ndarray:
    """``[S, 2]`` the grid points MARBLER's ``generate_initial_locations`` can place a robot (or prey) at.

    The simulator's ``generate_initial_conditions`` grid: ``x_range = floor(width / spacing)``,
    ``y_range = floor(height / spacing)``, cell codes ``c = 1 .. x_range * y_range`` (note the +1), ``(ix, iy) =
    divmod(c, y_range)``, point ``(ix * spacing - width / 2, iy * spacing - height / 2)``; MARBLER then shifts x by
    ``-(width / 2 - threshold)`` (``spawn_left``) or ``+(width / 2 - threshold)``.
    """
    x_range, y_range = int(np.floor(width / spacing)), int(np.floor(height / spacing))
    if x_range < 1 or y_range < 1:
        raise ValueError(f"spacing {spacing!r} is larger than the spawn area {width!r} x {height!r}")
    shift = -(width / 2 - threshold) if spawn_left else (width / 2 - threshold)
    codes = np.arange(1, x_range * y_range + 1)
    ix, iy = np.divmod(codes, y_range)
    slots = np.stack([ix * spacing - width / 2 + shift, iy * spacing - height / 2], axis=-1)
    return np.round(slots, 10).astype(np.float32)


def sample_slots(key, slots: np.ndarray, count: int) -> jax.Array:
    """``[count, 2]`` distinct slots drawn uniformly without replacement."""
    if count > slots.shape[0]:
        raise ValueError(f"cannot place {count} items on a spawn grid of {slots.shape[0]} slots")
    chosen = jax.random.permutation(key, slots.shape[0])[:count]
    return jnp.asarray(slots)[chosen]


# ------------------------------------------------------------------------------------- one env step's ticks


@dataclasses.dataclass(frozen=True)
class WaypointTracking:
    """How one env step drives the robots to their waypoints (MARBLER's ``roboEnv.step`` inner loop).

    Attributes:
      update_frequency: simulator ticks per env step (Material Transport 74, Predator Capture Prey 29).
      control_period: ticks between controller/barrier refreshes; the unicycle command is held in between (15).
      barrier: the SI barrier certificate, or None to drive without one.
      stop_on_violation: freeze the robots from the first tick that ends in a collision or boundary violation
        (MARBLER stops the step there and ends the episode).
    """

    update_frequency: int
    control_period: int = CONTROL_PERIOD
    barrier: _barrier.SIBarrier | None = _barrier.SIBarrier()
    stop_on_violation: bool = True

    def __post_init__(self):
        for field in ("update_frequency", "control_period"):
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{field} must be a positive integer, got {value!r}")

    def __call__(self, poses: jax.Array, goals: jax.Array):
        """Run the ticks: ``(poses [N, 3], boundary [N] bool, collision [N] bool)``.

        ``boundary`` / ``collision`` flag the robots involved in the first violating tick (all false if none).
        Violations are tested on the poses *after* each tick.
        """
        num_blocks = -(-self.update_frequency // self.control_period)
        num_agents = poses.shape[0]

        def block(carry, block_index):
            carry, multipliers = carry
            # warm start: the previous refresh's barrier duals (the active pairs change slowly)
            dxu, multipliers = safe_unicycle_command(carry[0], goals, self.barrier, multipliers)

            def tick(carry, tick_index):
                poses, stopped, seen, boundary, collision = carry
                active = (block_index * self.control_period + tick_index < self.update_frequency) & ~stopped
                moved = unicycle_step(poses, dxu)
                new_boundary = boundary_violations(moved)
                new_collision = jnp.any(collision_pairs(moved), axis=-1)
                violated = jnp.any(new_boundary) | jnp.any(new_collision)
                poses = jnp.where(active, moved, poses)
                first = active & violated & ~seen
                boundary = jnp.where(first, new_boundary, boundary)
                collision = jnp.where(first, new_collision, collision)
                seen = seen | first
                if self.stop_on_violation:
                    stopped = stopped | first
                return (poses, stopped, seen, boundary, collision), None

            carry, _ = jax.lax.scan(tick, carry, jnp.arange(self.control_period))
            return (carry, multipliers), None

        no_flags = jnp.zeros((num_agents,), bool)
        start = (poses, jnp.array(False), jnp.array(False), no_flags, no_flags)
        multipliers = None
        if self.barrier is not None and num_agents >= 2:
            multipliers = jnp.zeros(_barrier.round_robin_schedule(num_agents).shape, poses.dtype)
        ((poses, _, _, boundary, collision), _), _ = jax.lax.scan(block, (start, multipliers), jnp.arange(num_blocks))
        return poses, boundary, collision
