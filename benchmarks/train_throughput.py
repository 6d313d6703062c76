"""Training throughput of the engine: env-steps/s (all seeds counted), compile time, achieved GFLOP/s vs this
machine's sustained matmul rate, peak memory, and a per-phase time split.

Two rates to hold the achieved GFLOP/s against: ``% peak`` uses the sustained 1024^3 matmul rate; ``% shape`` uses the
rate this CPU reaches on the update's own matmul shapes (each ``dot_general`` of the update timed alone in a compiled
chain and weighted by how often it runs: :func:`shape_matched_matmul_gflops`). 100% of the latter means the update
runs as fast as its matmuls alone would at those shapes.

Cases live in :data:`CASES`: {qmix, mappo, dagger} x {cash, rnn-exp} on Firefighting at the paper configuration (DAgger:
the CPU preset). Every (case, seeds) cell runs in its own subprocess so that peak memory (max RSS) is its own.

    .venv/bin/python benchmarks/train_throughput.py                       # QMIX x {CASH, RNN-EXP} x {1, 10} seeds
    .venv/bin/python benchmarks/train_throughput.py --cases mappo-cash mappo-rnn-exp --seeds 1
    .venv/bin/python benchmarks/train_throughput.py --cases dagger-cash dagger-rnn-exp --seeds 1 3

The reference code's figures live in ``reference_throughput.yaml`` (with the conditions each was measured under:
date, machine, JAX version, budget, evaluation on or off, compile). After the table every measured cell is compared
with every reference entry for its (case, seeds), one line each, and each line names that entry's conditions; only the
lines marked ``like for like`` compare the same work (periodic evaluation off in both). Our figures never include
evaluation: the benchmark times the compiled training chunk alone (evaluation is timed separately, per call).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import Callable

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import reference_figures  # noqa: E402  (this folder)

@dataclass(frozen=True)
class Case:
    """A benchmark case: ``build(num_seeds) -> TrainConfig`` and its default timing (an update is one DAgger iteration)."""

    build: Callable[[int], object]
    chunk: int = 25
    updates: int = 100


CASES: dict[str, Case] = {}


def register_case(name: str, chunk: int = 25, updates: int = 100):
    """Decorator: ``builder(num_seeds) -> TrainConfig`` becomes benchmark case ``name``."""

    def register(builder):
        CASES[name] = Case(builder, chunk, updates)
        return builder

    return register


def _paper_config(algo: str, arch: str, seeds: int, preset: str = "paper"):
    from cashmarl.training import config as C

    # The presets carry the paper configurations: QMIX 8 envs x 50 steps per update, batch 32 episodes, CASH 64/32,
    # RNN 128; MAPPO 16 envs x 50 steps, 4 epochs x 4 minibatches, CASH 32/16, RNN 128; DAgger (cpu preset) 200
    # episodes and 100 gradient steps of 64 episodes per iteration.
    return C.build_config(algo, "firefighting", arch, preset_name=preset, overrides={
        "run": {"num_seeds": seeds, "progress": False, "tensorboard": False},
    })


for _algo, _chunk, _updates, _preset in (("qmix", 25, 100, "paper"), ("mappo", 5, 60, "paper"),
                                          ("dagger", 1, 3, "cpu")):
    for _arch in ("cash", "rnn-exp"):
        register_case(f"{_algo}-{_arch}", _chunk, _updates)(
            lambda seeds, algo=_algo, arch=_arch, preset=_preset: _paper_config(algo, arch, seeds, preset))


def sustained_matmul_gflops(size: int = 1024, repeats: int = 20) -> float:
    """Best-of-3 float32 matmul rate of this machine (GFLOP/s), measured with the same XLA runtime."""
    import jax
    import jax.numpy as jnp

    a = jax.random.normal(jax.random.PRNGKey(0), (size, size), jnp.float32)

    @jax.jit
    def chain(x):
        def body(y, _):
            return (y @ a) * (1.0 / size**0.5), None

        return jax.lax.scan(body, x, None, length=repeats)[0]

    chain(a).block_until_ready()
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        chain(a).block_until_ready()
        best = min(best, time.perf_counter() - t0)
    return 2 * size**3 * repeats / best / 1e9


def dot_shapes(fn, *args) -> dict:
    """Every ``dot_general`` of ``fn(*args)``'s jaxpr: ``{(lhs shape, rhs shape, dimension numbers): times run}``,
    with ``scan`` bodies counted times their length (XLA's cost analysis counts a loop body once, whatever its trip
    count), the larger branch of a ``cond`` and a ``while`` body once (unknown trip count)."""
    import jax

    def collect(jaxpr, times: float, found: dict) -> dict:
        for eqn in jaxpr.eqns:
            name = eqn.primitive.name
            if name == "dot_general":
                key = (tuple(eqn.invars[0].aval.shape), tuple(eqn.invars[1].aval.shape),
                       eqn.params["dimension_numbers"])
                found[key] = found.get(key, 0.0) + times
            elif name == "scan":
                collect(eqn.params["jaxpr"].jaxpr, times * eqn.params["length"], found)
            elif name == "cond":
                branches = [collect(b.jaxpr, times, {}) for b in eqn.params["branches"]]
                biggest = max(branches, key=matmul_flops)
                for k, v in biggest.items():
                    found[k] = found.get(k, 0.0) + v
            else:
                for param in eqn.params.values():
                    inner = getattr(param, "jaxpr", None)
                    if inner is not None:
                        collect(getattr(inner, "jaxpr", inner), times, found)
        return found

    return collect(jax.make_jaxpr(fn)(*args).jaxpr, 1.0, {})


def matmul_flops(dots: dict) -> float:
    """Model FLOPs of :func:`dot_shapes`' matmuls: 2·M·N·K each, times how often it runs. Elementwise work is not
    counted, so this is the number to hold against a matmul rate."""
    return sum(_dot_flops(key) * times for key, times in dots.items())


def _dot_flops(key) -> float:
    import math

    lhs, _, ((lhs_contract, rhs_contract), (lhs_batch, rhs_batch)) = key
    free = math.prod(d for i, d in enumerate(lhs) if i not in lhs_contract and i not in lhs_batch)
    rhs = key[1]
    rhs_free = math.prod(d for i, d in enumerate(rhs) if i not in rhs_contract and i not in rhs_batch)
    return 2.0 * math.prod(lhs[d] for d in lhs_batch) * free * rhs_free * math.prod(lhs[d] for d in lhs_contract)


def shape_matched_matmul_gflops(dots: dict, min_seconds: float = 0.02) -> float:
    """The matmul rate this CPU reaches on *the model's own* matmul shapes: every ``dot_general`` of ``dots`` timed
    alone (a chain of them inside one compiled loop, so per-op dispatch counts as it does in training), weighted by
    how often it runs. A run at 100% of this rate would spend its whole time in matmuls of these shapes."""
    import jax
    import jax.numpy as jnp

    total_flops, total_seconds = 0.0, 0.0
    for key, times in dots.items():
        lhs_shape, rhs_shape, dims = key
        lhs = jax.random.normal(jax.random.PRNGKey(1), lhs_shape, jnp.float32)
        rhs = jax.random.normal(jax.random.PRNGKey(2), rhs_shape, jnp.float32)

        def chain(lhs, rhs, repeats):
            def body(carry, _):
                out = jax.lax.dot_general(lhs * carry, rhs, dims)
                return 1.0 + 1e-12 * out.reshape(-1)[0], None  # a data dependency: no hoisting, no overlap
            return jax.lax.scan(body, jnp.float32(1.0), None, length=repeats)[0]

        repeats = 16
        while True:
            program = jax.jit(chain, static_argnums=2)
            program(lhs, rhs, repeats).block_until_ready()
            t0 = time.perf_counter()
            program(lhs, rhs, repeats).block_until_ready()
            seconds = time.perf_counter() - t0
            if seconds >= min_seconds or repeats >= 4096:
                break
            repeats *= 4
        total_flops += times * _dot_flops(key)
        total_seconds += times * seconds / repeats
    return total_flops / total_seconds / 1e9


def _flops(compiled) -> float:
    analysis = compiled.cost_analysis()
    if isinstance(analysis, (list, tuple)):
        analysis = analysis[0] if analysis else {}
    return float((analysis or {}).get("flops", float("nan")))


def measure(case: str, seeds: int, updates: int, chunk: int, rate_only: bool = False) -> dict:
    """One benchmark cell, in this process. ``rate_only``: env-steps/s and compile time alone (no FLOP counts,
    shape-matched rate, phase split or evaluation timing), for quick before / after comparisons."""
    import jax
    import jax.numpy as jnp

    from cashmarl.training import engine

    config = CASES[case].build(seeds)
    t0 = time.perf_counter()
    algorithm = engine.build_algorithm(config)
    keys = engine.seed_keys(config.run.seed, seeds)
    states = engine._stack([algorithm.init(k, i) for i, k in enumerate(keys)])
    jax.block_until_ready(states)
    init_s = time.perf_counter() - t0

    t0 = time.perf_counter()
    program = engine.compile_chunk(algorithm, chunk, states)
    compile_s = time.perf_counter() - t0
    if not rate_only:
        one_state = jax.tree.map(lambda x: x[0], states)
        dots = dot_shapes(lambda s: algorithm.update(s)[0], one_state)  # per seed, from the jaxpr
        flops_per_update = matmul_flops(dots)
        shape_rate = shape_matched_matmul_gflops(dots)
        xla_flops_per_update = _flops(program) / chunk / seeds  # XLA's count (loop bodies once) for reference

    # Warm up past the replay warm-up (the first updates skip learning) so timed chunks do the full work.
    states, metrics = program(states)
    jax.block_until_ready(metrics)
    timed_chunks = max(1, updates // chunk)
    chunk_seconds, chunk_cpu_seconds = [], []
    for _ in range(timed_chunks):
        t0, cpu0 = time.perf_counter(), time.process_time()
        states, metrics = program(states)
        jax.block_until_ready(metrics)
        chunk_seconds.append(time.perf_counter() - t0)
        chunk_cpu_seconds.append(time.process_time() - cpu0)
    # The median chunk: robust to the bursts of interference this shared machine shows (the mean is reported too).
    import statistics

    train_s = statistics.median(chunk_seconds) * timed_chunks
    mean_steps_per_s = timed_chunks * chunk * algorithm.env_steps_per_update * seeds / sum(chunk_seconds)
    env_steps = timed_chunks * chunk * algorithm.env_steps_per_update * seeds
    # CPU seconds (all threads) per update: less sensitive than wall-clock to other processes on a shared machine,
    # so the better figure for before / after comparisons there (it ignores any gain from running ops concurrently).
    cpu_ms_per_update = 1e3 * statistics.median(chunk_cpu_seconds) / chunk
    if rate_only:
        return {"case": case, "seeds": seeds, "env_steps_per_s": env_steps / train_s,
                "env_steps_per_s_mean": mean_steps_per_s, "compile_s": compile_s, "init_s": init_s,
                "cpu_ms_per_update": cpu_ms_per_update, "wall_ms_per_update": 1e3 * train_s / (timed_chunks * chunk)}

    # Per-phase split (QMIX): collection alone vs one full update, each as its own compiled scan.
    phases = {}
    if hasattr(algorithm, "_exploring_policy"):
        from cashmarl.training import rollout

        def collect(state):
            return rollout.rollout_episodes(
                algorithm.train_env, algorithm._exploring_policy(0.1), state.params["agent"], state.key,
                algorithm.algo.num_envs,
            ).team_rewards.sum()

        def collect_chunk(s):
            # a different key every iteration, so XLA cannot hoist the (otherwise loop-invariant) rollout
            return jax.lax.map(
                lambda i: jax.vmap(collect)(s.replace(key=jax.vmap(jax.random.fold_in, (0, None))(s.key, i))).sum(),
                jnp.arange(chunk),
            )

        collect_all = jax.jit(collect_chunk)
        collect_all(states).block_until_ready()
        t1 = time.perf_counter()
        collect_all(states).block_until_ready()
        collect_s = (time.perf_counter() - t1) / chunk
        update_s = train_s / (timed_chunks * chunk)
        phases = {"collect_ms_per_update": 1e3 * collect_s, "learn_ms_per_update": 1e3 * (update_s - collect_s)}

    evaluate = jax.jit(jax.vmap(algorithm.evaluate))
    eval_keys = jnp.stack([jax.random.fold_in(k, 1) for k in keys])
    t0 = time.perf_counter()
    jax.block_until_ready(evaluate(states, eval_keys))
    eval_compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(evaluate(states, eval_keys))
    eval_s = time.perf_counter() - t0

    steps_per_s = env_steps / train_s
    gflops = flops_per_update * seeds * timed_chunks * chunk / train_s / 1e9
    return {
        "case": case,
        "seeds": seeds,
        "env_steps_per_s": steps_per_s,
        "env_steps_per_s_mean": mean_steps_per_s,
        "cpu_ms_per_update": cpu_ms_per_update,
        "compile_s": compile_s,
        "init_s": init_s,
        "mflop_per_env_step": flops_per_update / algorithm.env_steps_per_update / 1e6,
        "xla_mflop_per_env_step": xla_flops_per_update / algorithm.env_steps_per_update / 1e6,
        "achieved_gflops": gflops,
        "shape_matched_gflops": shape_rate,
        "eval_compile_s": eval_compile_s,
        "eval_call_s": eval_s,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        # DAgger: an update is one iteration of `updates_per_iteration` gradient steps
        "gradient_steps_per_s": getattr(config.algorithm, "updates_per_iteration", 1) * seeds * timed_chunks * chunk
        / train_s,
        **phases,
    }


def format_comparisons(results: list[dict], reference: dict) -> list[str]:
    """One line per (measured cell, reference entry of the same case and seeds): the steady env-steps/s ratio and
    the compile ratio, each line ending with the reference entry's conditions
    (:func:`reference_figures.condition`). Like-for-like entries come first."""
    lines = []
    for r in results:
        entries = [e for e in reference["throughput"] if (e["case"], e["seeds"]) == (r["case"], r["seeds"])]
        for entry in sorted(entries, key=lambda e: not e["like_for_like"]):
            ref_rate, ref_compile = entry["steady_env_steps_per_s"], entry["compile_s"]
            if not ref_compile:
                compile_text = f"compile {r['compile_s']:.1f} s (reference's not measured)"
            elif ref_compile >= r["compile_s"]:
                compile_text = f"compile {r['compile_s']:.1f} vs {ref_compile:g} s ({ref_compile / r['compile_s']:.1f}x shorter)"
            else:
                compile_text = f"compile {r['compile_s']:.1f} vs {ref_compile:g} s ({r['compile_s'] / ref_compile:.1f}x longer)"
            lines.append(f"{r['case']} x {r['seeds']} seed(s): {r['env_steps_per_s']:,.0f} vs {ref_rate:,.0f} "
                         f"env-steps/s = {r['env_steps_per_s'] / ref_rate:.2f}x; {compile_text}  "
                         f"({reference_figures.condition(entry)})")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", nargs="+", default=["qmix-cash", "qmix-rnn-exp"], choices=sorted(CASES))
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 10])
    parser.add_argument("--updates", type=int, default=None,
                        help="timed updates per cell after one warm-up chunk (default: the case's; QMIX 100)")
    parser.add_argument("--chunk", type=int, default=None, help="updates per compiled chunk (default: the case's)")
    parser.add_argument("--rate-only", action="store_true",
                        help="measure env-steps/s and compile time only (quick before / after comparisons)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.child:
        case = CASES[args.cases[0]]
        print(json.dumps(measure(args.cases[0], args.seeds[0], args.updates or case.updates, args.chunk or case.chunk,
                                 args.rate_only)))
        return 0

    if not args.rate_only:
        peak = sustained_matmul_gflops()
        print(f"sustained float32 matmul rate (1024^3, XLA CPU, {os.cpu_count()} cores): {peak:.1f} GFLOP/s")
    results = []
    for case in args.cases:
        for seeds in args.seeds:
            cmd = [sys.executable, __file__, "--child", "--cases", case, "--seeds", str(seeds)]
            cmd += ["--updates", str(args.updates)] if args.updates else []
            cmd += ["--chunk", str(args.chunk)] if args.chunk else []
            cmd += ["--rate-only"] if args.rate_only else []
            out = subprocess.run(cmd, capture_output=True, text=True)
            if out.returncode != 0:
                print(f"{case} x {seeds} seeds failed:\n{out.stderr[-2000:]}")
                continue
            result = json.loads(out.stdout.strip().splitlines()[-1])
            results.append(result)
            print(json.dumps(result))
    if args.rate_only:
        for r in results:
            print(f"{r['case']:<14}{r['seeds']:>3} seed(s): {r['env_steps_per_s']:>9,.0f} env-steps/s (median chunk; "
                  f"mean {r['env_steps_per_s_mean']:,.0f}); per update {r['wall_ms_per_update']:.1f} ms wall, "
                  f"{r['cpu_ms_per_update']:.1f} ms CPU; compile {r['compile_s']:.1f} s (the training chunk; "
                  f"before it the build and the per-seed init {r['init_s']:.1f} s)")
        results_table = []
    else:
        results_table = results
    header = (f"{'case':<14}{'seeds':>6}{'env-steps/s':>13}{'compile s':>11}"
              f"{'MFLOP/step':>11}{'GFLOP/s':>9}{'% peak':>8}{'shape GF':>9}{'% shape':>8}{'collect ms':>11}"
              f"{'learn ms':>10}{'peak MiB':>10}")
    if results_table:
        print(header)
        print("-" * len(header))
    for r in results_table:
        print(f"{r['case']:<14}{r['seeds']:>6}{r['env_steps_per_s']:>13,.0f}{r['compile_s']:>11.1f}"
              f"{r['mflop_per_env_step']:>11.2f}{r['achieved_gflops']:>9.1f}"
              f"{100 * r['achieved_gflops'] / peak:>7.1f}%{r['shape_matched_gflops']:>9.1f}"
              f"{100 * r['achieved_gflops'] / r['shape_matched_gflops']:>7.0f}%"
              f"{r.get('collect_ms_per_update', float('nan')):>11.1f}"
              f"{r.get('learn_ms_per_update', float('nan')):>10.1f}{r['peak_rss_mib']:>10.0f}")
    lines = format_comparisons(results, reference_figures.load())
    if lines:
        print(f"\nvs the reference code ({reference_figures.DATA_FILE.name}; cashmarl: this run, training only, "
              "no evaluation):")
        print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
