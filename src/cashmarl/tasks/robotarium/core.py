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


def wrap_angle(theta: jax.Array) -> jax.Array:
    """``theta`` wrapped to ``(-pi, pi]`` (float32 ``pi``): unchanged when already inside, else shifted by a multiple
    of ``2 pi``.

    The simulator wraps with ``arctan2(sin(theta), cos(theta))``; that is the same angle, and in float32 it is about
    10x dearer on XLA:CPU (arctan2 is not vectorised) and rounds an angle that is already inside by up to ~1 ulp.
    The two differ in representation only at ``+-pi``: there ``arctan2`` flips the sign, this keeps ``pi``.
    """
    pi = jnp.asarray(np.pi, theta.dtype)
    wrapped = theta - 2 * pi * jnp.round(theta / (2 * pi))
    # the rounding of the shift can land one ulp outside; one more shift puts it back
    return jnp.where(wrapped > pi, wrapped - 2 * pi, jnp.where(wrapped <= -pi, wrapped + 2 * pi, wrapped))


def unicycle_step(poses: jax.Array, dxu: jax.Array, time_step: float = TIME_STEP) -> jax.Array:
    """One explicit-Euler tick of the unicycle model (all terms with the old heading); heading wrapped to (-pi, pi]
    (:func:`wrap_angle`)."""
    x, y, theta = poses[:, 0], poses[:, 1], poses[:, 2]
    v, omega = dxu[:, 0], dxu[:, 1]
    new_theta = wrap_angle(theta + time_step * omega)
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


def _safe_unicycle_command(x, y, cos, sin, goals, barrier, multipliers):
    """:func:`safe_unicycle_command` on poses given as rows ``x, y`` and ``cos / sin(theta)`` (same arithmetic)."""
    xi = jnp.stack([x + PROJECTION_DISTANCE * cos, y + PROJECTION_DISTANCE * sin], axis=-1)
    dxi = si_position_controller(xi, goals)
    if barrier is not None:
        dxi, multipliers = barrier.solve(dxi, xi, multipliers)
    v = cos * dxi[:, 0] + sin * dxi[:, 1]
    omega = (-sin * dxi[:, 0] + cos * dxi[:, 1]) / PROJECTION_DISTANCE
    dxu = jnp.stack([v, jnp.clip(omega, -SI_ANGULAR_VELOCITY_LIMIT, SI_ANGULAR_VELOCITY_LIMIT)], axis=-1)
    return clip_unicycle_velocities(dxu), multipliers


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

        The arithmetic of :func:`unicycle_step`, :func:`boundary_violations`, :func:`collision_pairs` and
        :func:`safe_unicycle_command`, arranged for speed (docs/robotarium.md, "Throughput"):

        - the pose is carried as rows ``x, y, theta, cos(theta), sin(theta)``: one cos/sin pair per tick, shared
          by the motion, the collision test and the controller;
        - the sequential loop only moves the robots; the violation tests of a block's ticks run afterwards on the
          whole block's path at once. With ``stop_on_violation`` the robots end the block where its first
          violating tick left them and do not move again, exactly as if they had stopped there;
        - the blocks of ``control_period`` ticks are static (a scan over the full blocks, then the shorter last
          one), so no tick is masked out.
        """
        num_agents = poses.shape[0]
        period = self.control_period
        full_blocks, last_ticks = divmod(self.update_frequency, period)
        off_diagonal = ~np.eye(num_agents, dtype=bool)

        def move(dxu, rows):
            """One :func:`unicycle_step` of ``rows [5, N]``, with the carried cos / sin of the heading."""
            x, y, theta, cos, sin = (rows[:, k] for k in range(5))
            v, omega = dxu[:, 0], dxu[:, 1]
            new_theta = theta + TIME_STEP * omega
            new_theta = wrap_angle(new_theta)
            return jnp.stack([x + TIME_STEP * cos * v, y + TIME_STEP * sin * v, new_theta,
                              jnp.cos(new_theta), jnp.sin(new_theta)], axis=-1)

        def violations(path):
            """:func:`boundary_violations` and ``any(collision_pairs, -1)`` of every tick: ``[T, N]`` each."""
            x, y, _, cos, sin = (path[..., k] for k in range(5))  # [T, N] each
            boundary = (x < ARENA[0]) | (x > ARENA[1]) | (y < ARENA[2]) | (y > ARENA[3])
            point_x, point_y = x + COLLISION_OFFSET * cos, y + COLLISION_OFFSET * sin
            dx, dy = point_x[:, :, None] - point_x[:, None, :], point_y[:, :, None] - point_y[:, None, :]
            close = (jnp.sqrt(dx * dx + dy * dy) <= COLLISION_DIAMETER) & off_diagonal
            return boundary, jnp.any(close, axis=-1)

        def block(carry, ticks):
            rows, seen, boundary, collision, multipliers = carry
            x, y, _, cos, sin = (rows[:, k] for k in range(5))
            # warm start: the previous refresh's barrier duals (the active pairs change slowly)
            dxu, multipliers = _safe_unicycle_command(x, y, cos, sin, goals, self.barrier, multipliers)
            end, path = jax.lax.scan(lambda r, _: (move(dxu, r),) * 2, rows, length=ticks)  # path [T, 5, N]
            tick_boundary, tick_collision = violations(path)
            tick_violated = jnp.any(tick_boundary | tick_collision, axis=-1)  # [T]
            found = jnp.any(tick_violated)
            # one-hot of the first violating tick (selects without a batched gather; exact: one non-zero term)
            first = tick_violated & (jnp.cumsum(tick_violated.astype(jnp.int32)) == 1)
            new = ~seen & found
            boundary = jnp.where(new, jnp.any(first[:, None] & tick_boundary, axis=0), boundary)
            collision = jnp.where(new, jnp.any(first[:, None] & tick_collision, axis=0), collision)
            if self.stop_on_violation:
                stop_rows = jnp.sum(jnp.where(first[:, None, None], path, 0.0), axis=0)
                rows = jnp.where(seen, rows, jnp.where(found, stop_rows, end))
            else:
                rows = end
            return rows, seen | found, boundary, collision, multipliers

        no_flags = jnp.zeros((num_agents,), bool)
        x, y, theta = poses[:, 0], poses[:, 1], poses[:, 2]
        multipliers = None
        if self.barrier is not None and num_agents >= 2:
            multipliers = jnp.zeros(_barrier.round_robin_schedule(num_agents).shape, poses.dtype)
        carry = (jnp.stack([x, y, theta, jnp.cos(theta), jnp.sin(theta)], axis=-1), jnp.array(False), no_flags, no_flags,
                 multipliers)
        if full_blocks:
            carry, _ = jax.lax.scan(lambda c, _: (block(c, period), None), carry, length=full_blocks)
        if last_ticks:
            carry = block(carry, last_ticks)
        rows, _, boundary, collision, _ = carry
        return rows[:, :3], boundary, collision
