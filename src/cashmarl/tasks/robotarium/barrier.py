"""MARBLER's single-integrator barrier certificate as a small QP per control refresh, solved in JAX.

For SI velocities ``u_i`` of the projected points ``x_i`` (nominal ``u_hat_i``, first scaled to norm <= 0.2):

    minimise ||u - u_hat||^2  subject to, for every pair i < j with e = x_i - x_j, h = ||e||^2 - R^2:
        -2 e^T u_i + 2 e^T u_j <= gamma(h) * h^3,   gamma = 100 if h >= 0 else 1e6

(R = 0.2; no velocity or boundary constraints in the QP.) This is the Euclidean projection of ``u_hat`` onto an
intersection of ``N(N-1)/2`` half-spaces in ``R^{2N}``, which Hildreth's method (cyclic coordinate ascent on the
dual, exact line search per constraint) solves exactly in the limit and monotonically; each update touches the
4 entries of the two robots of one pair, so pairs without a common robot are updated together (round-robin
rounds). When the nominal command is already safe (the usual case: robots far
apart) the first sweep changes nothing and the loop ends. docs/robotarium.md ("Barrier certificate") says why
this solver was chosen over ``jaxopt.OSQP`` / ``qpax``.

References:
  Wang, Ames, Egerstedt, "Safety barrier certificates for collisions-free multirobot systems", IEEE T-RO 2017.
  Hildreth, "A quadratic programming procedure", Naval Research Logistics Quarterly 1957.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np


def limit_norm(vectors: jax.Array, limit: float) -> jax.Array:
    """Scale each row of ``[N, 2]`` down to norm ``<= limit`` (rows already inside are unchanged)."""
    norms = jnp.linalg.norm(vectors, axis=-1, keepdims=True)
    return jnp.where(norms > limit, vectors * (limit / jnp.where(norms > 0, norms, 1.0)), vectors)


@functools.lru_cache(maxsize=None)
def round_robin_schedule(num_agents: int) -> np.ndarray:
    """``[R, P]`` int32 constraint indices (into ``np.triu_indices(N, 1)`` order) grouped into rounds of disjoint
    pairs: the circle method of round-robin tournaments, ``R = N - 1`` rounds of ``N / 2`` pairs (N even; for odd
    N a dummy robot pads the schedule and its pairs point at index ``M``, a padding constraint).

    Hildreth updates of pairs that share no robot touch disjoint variables, so a round is exactly equal to doing
    its updates one after the other: a sweep costs ``R`` vectorised rounds instead of ``M`` sequential updates.
    """
    padded = num_agents + (num_agents % 2)
    num_pairs = num_agents * (num_agents - 1) // 2
    players = list(range(padded))
    rounds = []
    for _ in range(padded - 1):
        row = []
        for k in range(padded // 2):
            a, b = sorted((players[k], players[padded - 1 - k]))
            row.append(a * num_agents - a * (a + 1) // 2 + (b - a - 1) if b < num_agents else num_pairs)
        rounds.append(row)
        players = [players[0], players[-1], *players[1:-1]]
    return np.asarray(rounds, np.int32)


def project_onto_pair_halfspaces(u_hat, normals, bounds, max_sweeps: int, tolerance: float, multipliers=None):
    """Hildreth's method for ``min ||u - u_hat||^2`` s.t. ``normals_k^T (u_j - u_i) <= bounds_k`` for every pair
    ``k = (i, j)``, the pairs in ``np.triu_indices(N, 1)`` order.

    The constraints of all ``N (N - 1) / 2`` pairs are visited in the rounds of :func:`round_robin_schedule`.

    Args:
      u_hat: ``[N, 2]`` nominal velocities.
      normals: ``[M, 2]`` the constraint's direction ``2 e`` (zero rows are skipped).
      bounds: ``[M]`` right-hand sides.
      max_sweeps: at most this many passes over the M constraints.
      tolerance: stop once a whole sweep moves ``u`` by less than ``tolerance * max(1, max |u|)`` (max-norm; relative
        for large commands, whose float32 resolution is coarser than any absolute tolerance).

      multipliers: ``[R, P]`` dual start (>= 0, in :func:`round_robin_schedule` layout), e.g. the previous
        control refresh's; None = zeros. Any start converges to the same projection; a close one in fewer sweeps.

    Returns:
      ``(u [N, 2], sweeps, multipliers [R, P])``: the projection, the number of sweeps run, the final duals.
    """
    num_agents = u_hat.shape[0]
    schedule = round_robin_schedule(num_agents)  # [R, P] static
    # Static per-round incidence: which robot is each slot's i / j (the padding slot gets no robot at all).
    triu_i, triu_j = np.triu_indices(num_agents, 1)
    real = schedule < len(triu_i)
    eye = np.eye(num_agents, dtype=np.float32)
    select_i = np.where(real[..., None], eye[np.where(real, triu_i[np.minimum(schedule, len(triu_i) - 1)], 0)], 0.0)
    select_j = np.where(real[..., None], eye[np.where(real, triu_j[np.minimum(schedule, len(triu_j) - 1)], 0)], 0.0)
    incidence = jnp.asarray(select_j - select_i)  # [R, P, N]: row k of round r is +1 at j, -1 at i
    # Per-round constraint data, gathered once per solve (the padding slot: zero normal, so a zero update).
    padded_normals = jnp.concatenate([normals, jnp.zeros((1, 2), normals.dtype)])[schedule]  # [R, P, 2]
    padded_bounds = jnp.concatenate([bounds, jnp.zeros((1,), bounds.dtype)])[schedule]  # [R, P]
    squared = 2.0 * jnp.sum(padded_normals * padded_normals, axis=-1)  # ||row of A||^2
    inverse = jnp.where(squared > 0, 1.0 / jnp.where(squared > 0, squared, 1.0), 0.0)
    scale = jnp.max(jnp.abs(padded_normals), axis=-1)

    # Each round's slots as static robot indices: the reads u_j - u_i and the writes u_i += delta n, u_j -= delta n
    # become slices of u (no matmul against the incidence, no gather/scatter: both are slow under vmap on XLA:CPU).
    # The same numbers as the incidence products (a +-1 / 0 row times u is exact), so the same iterates.
    slot_i = np.where(real, triu_i[np.minimum(schedule, len(triu_i) - 1)], -1)  # [R, P], -1 = padding slot
    slot_j = np.where(real, triu_j[np.minimum(schedule, len(triu_j) - 1)], -1)

    def rows_of(u, robots):
        """``[P, 2]`` u of the given robots (zeros for the padding slot)."""
        return jnp.stack([u[k] if k >= 0 else jnp.zeros_like(u[0]) for k in robots])

    def one_round(r, u, multipliers, moved):
        n, b, inv, n_max = padded_normals[r], padded_bounds[r], inverse[r], scale[r]
        difference = rows_of(u, slot_j[r]) - rows_of(u, slot_i[r])  # [P, 2]: u_j - u_i per slot
        slack = jnp.sum(n * difference, axis=-1) - b
        # Exact line search on each dual coordinate, kept at multiplier >= 0.
        delta = jnp.maximum(-multipliers[r], slack * inv)
        step = delta[:, None] * n  # [P, 2]
        rows = [u[k] for k in range(num_agents)]
        for slot, (i, j) in enumerate(zip(slot_i[r], slot_j[r])):
            if i >= 0:  # u_i += delta n, u_j -= delta n (a robot is in at most one slot of a round)
                rows[i], rows[j] = rows[i] + step[slot], rows[j] - step[slot]
        u = jnp.stack(rows)
        return u, multipliers.at[r].add(delta), jnp.maximum(moved, jnp.max(jnp.abs(delta) * n_max))

    def sweep(state):
        u, multipliers, _, sweeps = state
        moved = jnp.zeros((), u.dtype)
        for r in range(schedule.shape[0]):
            u, multipliers, moved = one_round(r, u, multipliers, moved)
        return u, multipliers, moved, sweeps + 1

    def not_done(state):
        u, _, moved, sweeps = state
        return (moved > tolerance * jnp.maximum(1.0, jnp.max(jnp.abs(u)))) & (sweeps < max_sweeps)

    if multipliers is None:
        multipliers, u_start = jnp.zeros(schedule.shape, u_hat.dtype), u_hat
    else:  # the primal point of the dual start: u = u_hat - sum_k multiplier_k a_k
        multipliers = jnp.where(jnp.asarray(real), jnp.maximum(multipliers, 0.0), 0.0)
        u_start = u_hat - jnp.einsum("rpn,rpd->nd", incidence, multipliers[..., None] * padded_normals)
    start = (u_start, multipliers, jnp.asarray(jnp.inf, u_hat.dtype), jnp.int32(0))
    u, multipliers, _, sweeps = jax.lax.while_loop(not_done, sweep, start)
    return u, sweeps, multipliers


@dataclasses.dataclass(frozen=True)
class SIBarrier:
    """MARBLER's single-integrator barrier certificate (the simulator's ``..._barrier_certificate2``).

    Attributes:
      safety_radius: ``R`` between projected points (0.2 in MARBLER's "safe" controller).
      barrier_gain: ``gamma`` while ``h >= 0`` (100).
      unsafe_barrier_gain: ``gamma`` once ``h < 0`` (1e6).
      magnitude_limit: nominal commands are scaled to this norm before the QP (0.2 m/s).
      max_sweeps, tolerance: Hildreth's stopping rule (see :func:`project_onto_pair_halfspaces`).
    """

    safety_radius: float = 0.2
    barrier_gain: float = 100.0
    unsafe_barrier_gain: float = 1e6
    magnitude_limit: float = 0.2
    max_sweeps: int = 200
    tolerance: float = 1e-6

    def __post_init__(self):
        for field in ("safety_radius", "barrier_gain", "unsafe_barrier_gain", "magnitude_limit", "tolerance"):
            value = getattr(self, field)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not value > 0:
                raise ValueError(f"SIBarrier.{field} must be a positive number, got {value!r}")
        if isinstance(self.max_sweeps, bool) or not isinstance(self.max_sweeps, int) or self.max_sweeps < 1:
            raise ValueError(f"SIBarrier.max_sweeps must be a positive integer, got {self.max_sweeps!r}")

    def constraints(self, xi: jax.Array):
        """``(pair_i, pair_j, normals [M, 2], bounds [M])`` of the QP for SI points ``xi [N, 2]``."""
        pair_i, pair_j = (jnp.asarray(a, jnp.int32) for a in np.triu_indices(xi.shape[0], 1))
        error = xi[pair_i] - xi[pair_j]
        h = jnp.sum(error * error, axis=-1) - self.safety_radius ** 2
        gain = jnp.where(h >= 0, self.barrier_gain, self.unsafe_barrier_gain)
        return pair_i, pair_j, 2.0 * error, gain * h ** 3

    def __call__(self, dxi: jax.Array, xi: jax.Array) -> jax.Array:
        """Certified SI velocities ``[N, 2]`` closest to the nominal ``dxi [N, 2]`` at SI points ``xi [N, 2]``."""
        return self.solve(dxi, xi)[0]

    def solve(self, dxi: jax.Array, xi: jax.Array, multipliers=None):
        """``(u [N, 2], multipliers)``: as :meth:`__call__`, from (and returning) a dual start for warm starts."""
        u_hat = limit_norm(dxi, self.magnitude_limit)
        if xi.shape[0] < 2:
            return u_hat, multipliers
        _, _, normals, bounds = self.constraints(xi)
        u, _, multipliers = project_onto_pair_halfspaces(u_hat, normals, bounds, self.max_sweeps, self.tolerance,
                                                         multipliers)
        return u, multipliers
