"""Env-steps per second of every cashmarl task under ``jit(vmap)``, random actions inside ``lax.scan``.

For each task variant and number of parallel envs: one compiled program resets the envs and runs ``--steps``
steps (auto-reset included) with uniformly random actions; we report the median of ``--repeats`` timed runs
(after a warm-up run; trace + compile time is reported separately). Prints a Markdown table.

Usage::

    .venv/bin/python benchmarks/env_throughput.py [--envs 1 64 512 4096] [--steps 200] [--repeats 3] [--jaxmarl]

``--jaxmarl`` adds JaxMARL's ``MPE_simple_spread_v3`` (needs the ``jaxmarl`` extra) as a baseline.
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax

import cashmarl

VARIANTS = {
    "firefighting (N=3)": ("firefighting", {}),
    "mining (N=4)": ("mining", {}),
    "firefighting (N=12, 3-NN)": ("firefighting", {"num_agents": 12, "neighbours": 3}),
    "mining (N=12, 3-NN)": ("mining", {"num_agents": 12, "neighbours": 3}),
    "material_transport (N=4)": ("material_transport", {}),
    "predator_capture_prey (N=4)": ("predator_capture_prey", {}),
    "material_transport (N=12, 3-NN)": ("material_transport", {"num_agents": 12, "neighbours": 3}),
    "predator_capture_prey (N=12, 3-NN)": ("predator_capture_prey", {"num_agents": 12, "neighbours": 3}),
}


def make_runner(env, num_envs: int, num_steps: int):
    """A jitted ``run(key) -> checksum`` that resets ``num_envs`` envs and steps them ``num_steps`` times."""
    num_agents = len(env.agents)

    def run(key):
        key_reset, key_run = jax.random.split(key)
        _, states = jax.vmap(env.reset)(jax.random.split(key_reset, num_envs))

        def one_step(states, step_key):
            key_act, key_step = jax.random.split(step_key)
            choices = jax.random.randint(key_act, (num_envs, num_agents), 0, 5)
            actions = {a: choices[:, i] for i, a in enumerate(env.agents)}
            _, states, rewards, _, _ = jax.vmap(env.step)(jax.random.split(key_step, num_envs), states, actions)
            return states, rewards[env.agents[0]].sum()

        _, checksums = jax.lax.scan(one_step, states, jax.random.split(key_run, num_steps))
        return checksums.sum()

    return jax.jit(run)


def measure(env, num_envs: int, num_steps: int, repeats: int) -> tuple[float, float]:
    """``(compile_seconds, env_steps_per_second)`` (median over ``repeats`` runs)."""
    start = time.perf_counter()
    run = make_runner(env, num_envs, num_steps).lower(jax.random.PRNGKey(0)).compile()
    compile_seconds = time.perf_counter() - start
    run(jax.random.PRNGKey(0)).block_until_ready()  # warm-up
    times = []
    for repeat in range(repeats):
        start = time.perf_counter()
        run(jax.random.PRNGKey(repeat + 1)).block_until_ready()
        times.append(time.perf_counter() - start)
    return compile_seconds, num_envs * num_steps / statistics.median(times)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 64, 512, 4096], help="parallel env counts")
    parser.add_argument("--steps", type=int, default=200, help="steps per timed run (lax.scan length)")
    parser.add_argument("--min-env-steps", type=int, default=20_000,
                        help="small env counts run more steps so one timed run does at least this many env-steps")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per cell (median reported)")
    parser.add_argument("--jaxmarl", action="store_true", help="also time JaxMARL's MPE_simple_spread_v3")
    parser.add_argument("--only", nargs="*", default=None, help="subset of variant names (substring match)")
    args = parser.parse_args(argv)

    variants = {label: (lambda n=name, o=options: cashmarl.make(n, **o)) for label, (name, options) in VARIANTS.items()}
    if args.jaxmarl:
        import jaxmarl

        variants["jaxmarl simple_spread (N=3)"] = lambda: jaxmarl.make("MPE_simple_spread_v3")
    if args.only:
        variants = {k: v for k, v in variants.items() if any(s in k for s in args.only)}

    print(f"jax {jax.__version__}, backend {jax.default_backend()}, {jax.device_count()} device(s); "
          f"max({args.steps}, {args.min_env_steps} / envs) steps per run, median of {args.repeats}; "
          "compile s = trace + XLA compile of the whole program\n")
    header = "| task | " + " | ".join(f"{n} envs" for n in args.envs) + " | compile s (per env count) |"
    print(header)
    print("|" + "---|" * (len(args.envs) + 2))
    for label, build in variants.items():
        env = build()
        cells, compiles = [], []
        for num_envs in args.envs:
            num_steps = max(args.steps, -(-args.min_env_steps // num_envs))
            compile_seconds, rate = measure(env, num_envs, num_steps, args.repeats)
            cells.append(f"{rate:,.0f}")
            compiles.append(f"{compile_seconds:.1f}")
        print(f"| {label} | " + " | ".join(cells) + f" | {' / '.join(compiles)} |", flush=True)


if __name__ == "__main__":
    main()
