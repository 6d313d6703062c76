"""MAPPO training-throughput cases at the paper configuration, for ``benchmarks/train_throughput.py``.

Cases: MAPPO × {CASH (actor 32, hypernetworks 16, critic 32), RNN-EXP (128)} on Firefighting, 16 envs × 50 steps,
4 epochs × 4 minibatches (policies_and_algorithms.md §9). For each case we compile the engine's own chunk program
(``scan`` over ``vmap``-over-seeds ``update``) and report:

* compile seconds (trace + XLA compile of one chunk),
* env-steps/s over every seed (median of ``--repeats`` timed chunks after a warm-up chunk; no evaluation),
* model FLOPs per update and achieved GFLOP/s, against this machine's sustained matmul rate measured in the same run.

FLOPs: XLA's cost analysis counts a loop body once, and MAPPO is loops (rollout, epochs, minibatches, GRU scans), so
we take XLA's count for *one* actor step (``[E, N]`` robots) and one critic step (``[E]`` world states), and count
``rollout_length × (actor + critic) × (1 + 3 × update_epochs)``: the rollout's forward pass plus, per epoch, a forward
and a backward pass (≈ 2× forward) over the whole window. Env and optimiser FLOPs are left out (small).

Usage (standalone)::

    .venv/bin/python benchmarks/cases_mappo.py [--chunk 5] [--repeats 3] [--seeds 1]

``train_throughput.py`` can import ``CASES`` and :func:`measure_case`.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from cashmarl.training import engine  # noqa: E402
from cashmarl.training.config import build_config  # noqa: E402

# name -> (algo, task, architecture, overrides); the presets carry the paper's widths and hyperparameters.
CASES = {
    "mappo-cash": ("mappo", "firefighting", "cash", {}),
    "mappo-rnn-exp": ("mappo", "firefighting", "rnn-exp", {}),
}

# Reference figures on this 2-core CPU (issue #5): JaxMARL MAPPO-RNN (GRU 128) ≈ 1.4k env-steps/s; the reference's
# MAPPO CASH ≈ 2.4k env-steps/s (1 seed, evaluating after every update) after a 60 s compile.
REFERENCE_ENV_STEPS_PER_S = {"mappo-cash": 2400.0, "mappo-rnn-exp": 1400.0}


def sustained_matmul_gflops(size: int = 1024, repeats: int = 5) -> float:
    """GFLOP/s of a jitted float32 ``[size, size] @ [size, size]`` chain (best of ``repeats``)."""
    a = jax.random.normal(jax.random.PRNGKey(0), (size, size), jnp.float32)

    @jax.jit
    def chain(x):
        def body(y, _):
            return (y @ a) * (1.0 / size**0.5), None

        return jax.lax.scan(body, x, None, length=8)[0]

    chain(a).block_until_ready()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        chain(a).block_until_ready()
        best = min(best, time.perf_counter() - start)
    return 8 * 2 * size**3 / best / 1e9


def _step_flops(fn, *args) -> float:
    cost = jax.jit(fn).lower(*args).compile().cost_analysis()
    if isinstance(cost, (list, tuple)):
        cost = cost[0]
    return float(cost.get("flops", 0.0))


def model_flops_per_update(algorithm, state) -> float:
    """Model FLOPs of one MAPPO update (see the module docstring for the counting rule)."""
    env, algo = algorithm.env, algorithm.algo
    inputs = jax.vmap(env.policy_inputs)(
        jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), algo.num_envs))[1]
    )
    resets = jnp.zeros((algo.num_envs,), bool)
    actor = _step_flops(algorithm.actor.step, state.actor_params, state.actor_carry, inputs, resets)
    critic = _step_flops(
        algorithm.critic.step, state.critic_params, state.critic_carry, algorithm.world_state(inputs), resets
    )
    return algo.rollout_length * (actor + critic) * (1 + 3 * algo.update_epochs)


def build_case(name: str, seeds: int = 1, overrides: dict | None = None):
    algo, task, architecture, case_overrides = CASES[name]
    merged = {**case_overrides, **(overrides or {})}
    merged.setdefault("run", {})
    merged["run"] = {**merged["run"], "num_seeds": seeds, "progress": False, "tensorboard": False}
    config = build_config(algo, task, architecture, overrides=merged)
    return config, engine.build_algorithm(config)


def measure_case(name: str, seeds: int = 1, chunk: int = 5, repeats: int = 3, matmul_gflops: float | None = None):
    """Compile time, env-steps/s (all seeds) and GFLOP/s of one case; returns a dict."""
    config, algorithm = build_case(name, seeds)
    states = jax.tree.map(lambda *xs: jnp.stack(xs), *[algorithm.init(k, i) for i, k in
                                                         enumerate(engine.seed_keys(config.run.seed, seeds))])
    start = time.perf_counter()
    program = engine._chunk_program(algorithm, chunk).lower(states).compile()
    compile_s = time.perf_counter() - start
    states, metrics = program(states)  # warm-up
    jax.block_until_ready(metrics)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        states, metrics = program(states)
        jax.block_until_ready(metrics)
        times.append(time.perf_counter() - start)
    seconds = statistics.median(times)
    env_steps = chunk * algorithm.env_steps_per_update * seeds
    flops = model_flops_per_update(algorithm, jax.tree.map(lambda x: x[0], states)) * chunk * seeds
    result = {
        "case": name,
        "seeds": seeds,
        "compile_s": compile_s,
        "env_steps_per_s": env_steps / seconds,
        "model_gflop_per_update": flops / chunk / seeds / 1e9,
        "achieved_gflops": flops / seconds / 1e9,
    }
    if matmul_gflops:
        result["matmul_share"] = result["achieved_gflops"] / matmul_gflops
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--chunk", type=int, default=5, help="updates per compiled chunk (timed unit)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)

    matmul = sustained_matmul_gflops()
    print(f"sustained float32 matmul (1024^3): {matmul:.1f} GFLOP/s on {jax.devices()[0].device_kind}")
    print("| case | seeds | compile s | env-steps/s | vs reference | GFLOP/update | GFLOP/s | share of matmul |")
    print("|---|---|---|---|---|---|---|---|")
    results = []
    for name in args.cases:
        for seeds in args.seeds:
            r = measure_case(name, seeds, args.chunk, args.repeats, matmul)
            results.append(r)
            print(
                f"| {name} | {seeds} | {r['compile_s']:.1f} | {r['env_steps_per_s']:,.0f} | "
                f"{r['env_steps_per_s'] / REFERENCE_ENV_STEPS_PER_S[name]:.1f}x | {r['model_gflop_per_update']:.2f} | "
                f"{r['achieved_gflops']:.1f} | {r['matmul_share']:.0%} |",
                flush=True,
            )
    return results


if __name__ == "__main__":
    main()
