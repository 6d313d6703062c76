"""MARBLER's single-integrator barrier certificate as a small QP per control refresh, solved in JAX.

For SI velocities ``u_i`` of the projected points ``x_i`` (nominal ``u_hat_i``, first scaled to norm <= 0.2):

    minimise ||u - u_hat||^2  subject to, for every pair i < j with e = x_i - x_j, h = ||e||^2 - R^2:
        -2 e^T u_i + 2 e^T u_j <= gamma(h) * h^3,   gamma = 100 if h >= 0 else 1e6

(R = 0.2; no velocity or boundary constraints in the QP.) This is the Euclidean projection of ``u_hat`` onto an
intersection of ``N(N-1)/2`` half-spaces in ``R^{2N}``, which Hildreth's method (cyclic coordinate ascent on the
dual, exact line search per constraint) solves exactly in the limit and monotonically; each update touches the
4 entries of the two robots of one pair. When the nominal command is already safe (the usual case: robots far
apart) the first sweep changes nothing and the loop ends. docs/robotarium.md ("Barrier certificate") says why
this solver was chosen over ``jaxopt.OSQP`` / ``qpax``.

References:
  Wang, Ames, Egerstedt, "Safety barrier certificates for collisions-free multirobot systems", IEEE T-RO 2017.
  Hildreth, "A quadratic programming procedure", Naval Research Logistics Quarterly 1957.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np


def limit_norm(vectors: jax.Array, limit: float) -> jax.Array:
    """Scale each row of ``[N, 2]`` down to norm ``<= limit`` (rows already inside are unchanged)."""
    norms = jnp.linalg.norm(vectors, axis=-1, keepdims=True)
    return jnp.where(norms > limit, vectors * (limit / jnp.where(norms > 0, norms, 1.0)), vectors)


def project_onto_pair_halfspaces(u_hat, pair_i, pair_j, normals, bounds, max_sweeps: int, tolerance: float):
    """Hildreth's method for ``min ||u - u_hat||^2`` s.t. ``normals_k^T (u_j - u_i) <= bounds_k`` for every pair k.

    Args:
      u_hat: ``[N, 2]`` nominal velocities.
      pair_i, pair_j: ``[M]`` int32 robot indices of each constraint.
      normals: ``[M, 2]`` the constraint's direction ``2 e`` (zero rows are skipped).
      bounds: ``[M]`` right-hand sides.
      max_sweeps: at most this many passes over the M constraints.
      tolerance: stop once a whole sweep moves ``u`` by less than this (m/s, max-norm).

    Returns:
      ``(u [N, 2], sweeps)``: the projection and the number of sweeps run.
    """
    squared = 2.0 * jnp.sum(normals * normals, axis=-1)  # ||row of A||^2: the row has n on u_j and -n on u_i
    inverse = jnp.where(squared > 0, 1.0 / jnp.where(squared > 0, squared, 1.0), 0.0)

    def one_constraint(carry, k):
        u, multipliers, moved = carry
        n = normals[k]
        slack = jnp.dot(n, u[pair_j[k]] - u[pair_i[k]]) - bounds[k]
        # Exact line search on the dual coordinate k, kept at multiplier >= 0.
        delta = jnp.maximum(-multipliers[k], slack * inverse[k])
        u = u.at[pair_i[k]].add(delta * n).at[pair_j[k]].add(-delta * n)
        return (u, multipliers.at[k].add(delta), jnp.maximum(moved, jnp.abs(delta) * jnp.max(jnp.abs(n)))), None

    def sweep(state):
        u, multipliers, _, sweeps = state
        (u, multipliers, moved), _ = jax.lax.scan(
            one_constraint, (u, multipliers, jnp.zeros((), u.dtype)), jnp.arange(normals.shape[0])
        )
        return u, multipliers, moved, sweeps + 1

    def not_done(state):
        return (state[2] > tolerance) & (state[3] < max_sweeps)

    start = (u_hat, jnp.zeros(normals.shape[0], u_hat.dtype), jnp.asarray(jnp.inf, u_hat.dtype), jnp.int32(0))
    u, _, _, sweeps = jax.lax.while_loop(not_done, sweep, start)
    return u, sweeps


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
        u_hat = limit_norm(dxi, self.magnitude_limit)
        if xi.shape[0] < 2:
            return u_hat
        pair_i, pair_j, normals, bounds = self.constraints(xi)
        u, _ = project_onto_pair_halfspaces(u_hat, pair_i, pair_j, normals, bounds, self.max_sweeps, self.tolerance)
        return u
