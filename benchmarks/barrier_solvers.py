"""Compare QP solvers for MARBLER's SI barrier certificate: accuracy against cvxopt (tight tolerances) and time.

Solvers: our Hildreth projection (cashmarl.tasks.robotarium.barrier), jaxopt.OSQP and qpax (each only if
installed: ``pip install jaxopt qpax``), all under ``jit(vmap)`` on a batch of near-collision configurations
(the cases where the QP is active). Prints one line per solver; see docs/robotarium.md for the measured figures.

    python benchmarks/barrier_solvers.py --num-agents 4 --batch 512
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from cashmarl.tasks.robotarium import barrier


def problems(rng, count: int, num_agents: int):
    """Robots on a jittered grid (spacing 0.17-0.3 m) commanded towards their centroid."""
    xs, us = [], []
    grid = np.stack(np.meshgrid(np.arange(6), np.arange(4)), -1).reshape(-1, 2)
    for _ in range(count):
        cells = grid[rng.permutation(len(grid))[:num_agents]]
        x = cells * rng.uniform(0.17, 0.3) + rng.normal(size=(num_agents, 2)) * 0.01
        u = -(x - x.mean(0)) * rng.uniform(0.5, 2) + rng.normal(size=(num_agents, 2)) * 0.05
        xs.append(x)
        us.append(u)
    return np.asarray(xs), np.asarray(us)


def dense_qp(certificate: barrier.SIBarrier, dxi, xi):
    """``(Q, c, G, h, u_hat)`` of ``min 1/2 u^T Q u + c^T u`` s.t. ``G u <= h`` (u stacked per robot)."""
    n = xi.shape[0]
    u_hat = barrier.limit_norm(dxi, certificate.magnitude_limit)
    pair_i, pair_j, normals, bounds = certificate.constraints(xi)
    rows = jnp.zeros((normals.shape[0], n, 2))
    rows = rows.at[jnp.arange(normals.shape[0]), pair_i].set(-normals).at[jnp.arange(normals.shape[0]), pair_j].set(normals)
    return 2 * jnp.eye(2 * n), -2 * u_hat.reshape(-1), rows.reshape(-1, 2 * n), bounds, u_hat


def timed(fn, *args, repeats: int = 5):
    jax.block_until_ready(fn(*args))
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - start)
    return best


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-agents", type=int, default=4)
    parser.add_argument("--batch", type=int, default=512)
    parser.add_argument("--reference-problems", type=int, default=100, help="how many to check against cvxopt")
    args = parser.parse_args()
    xs, us = problems(np.random.default_rng(0), args.batch, args.num_agents)
    xs32, us32 = jnp.asarray(xs, jnp.float32), jnp.asarray(us, jnp.float32)
    certificate = barrier.SIBarrier()

    reference = None
    try:
        from cvxopt import matrix, solvers

        solvers.options.update(show_progress=False, reltol=1e-10, abstol=1e-10, feastol=1e-10, maxiters=200)
        reference = []
        for x, u in zip(xs[: args.reference_problems], us[: args.reference_problems]):
            q, c, g, h, _ = (np.asarray(a, np.float64) for a in dense_qp(certificate, jnp.asarray(u), jnp.asarray(x)))
            reference.append(np.asarray(solvers.qp(matrix(q), matrix(c), matrix(g), matrix(h))["x"]).reshape(-1, 2))
        reference = np.asarray(reference)
    except ImportError:
        print("cvxopt not installed: accuracy not checked")

    solvers_to_run = {"hildreth (cashmarl)": jax.jit(jax.vmap(certificate))}
    try:
        import jaxopt

        osqp = jaxopt.OSQP(tol=1e-4, maxiter=100)

        def osqp_solve(dxi, xi):
            q, c, g, h, _ = dense_qp(certificate, dxi, xi)
            return osqp.run(params_obj=(q, c), params_ineq=(g, h)).params.primal.reshape(-1, 2)

        solvers_to_run["jaxopt.OSQP(tol=1e-4, maxiter=100)"] = jax.jit(jax.vmap(osqp_solve))
    except ImportError:
        print("jaxopt not installed")
    try:
        import qpax

        def qpax_solve(dxi, xi):
            q, c, g, h, _ = dense_qp(certificate, dxi, xi)
            n = q.shape[0]
            return qpax.solve_qp_primal(q, c, jnp.zeros((0, n)), jnp.zeros((0,)), g, h).reshape(-1, 2)

        solvers_to_run["qpax.solve_qp_primal"] = jax.jit(jax.vmap(qpax_solve))
    except ImportError:
        print("qpax not installed")

    for name, fn in solvers_to_run.items():
        out = np.asarray(fn(us32, xs32))
        seconds = timed(fn, us32, xs32)
        error = "" if reference is None else (
            f"max |u - cvxopt| {np.abs(out[: len(reference)] - reference).max():.2e} m/s")
        print(f"{name:38s} N={args.num_agents} batch={args.batch}: {seconds * 1e3:8.2f} ms  {error}")


if __name__ == "__main__":
    main()
