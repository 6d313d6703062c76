"""DAgger training-throughput cases, for ``benchmarks/train_throughput.py`` or standalone.

One engine update of DAgger is one whole iteration: collect ``trajectories_per_iteration`` episodes with the
β-mixture (expert + learner forward pass every step), append them to the FIFO buffer, then ``updates_per_iteration``
gradient steps on ``batch_size`` whole episodes. We compile the engine's own chunk program (``scan`` over
``vmap``-over-seeds ``update``) and report compile seconds, env-steps/s and gradient-steps/s (all seeds counted),
plus the split between collection and learning (each phase timed as its own compiled program).

Cases (name -> task, architecture, preset, overrides):

* ``dagger-cash`` / ``dagger-rnn-exp``: the CPU preset (CASH 32/16 vs RNN 64; 200 episodes and 100 updates of 32
  episodes per iteration) on Firefighting;
* ``dagger-paper-cash`` / ``dagger-paper-rnn-exp``: the paper's widths (CASH 2048/1024, 40M parameters; RNN 4096,
  100M) and Table "Hyperparameters for DAgger" — for accelerators (far too slow for a CPU).

Usage::

    .venv/bin/python benchmarks/cases_dagger.py [--cases dagger-cash dagger-rnn-exp] [--seeds 1 3] [--chunk 1]

``train_throughput.py`` users: ``import cases_dagger`` registers ``dagger-cash`` and ``dagger-rnn-exp`` with its
:func:`register_case` (it then also runs its generic ``measure``).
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

from cashmarl.algorithms import dagger  # noqa: E402
from cashmarl.training import engine  # noqa: E402
from cashmarl.training.config import build_config  # noqa: E402

CASES = {
    "dagger-cash": ("firefighting", "cash", "cpu"),
    "dagger-rnn-exp": ("firefighting", "rnn-exp", "cpu"),
    "dagger-paper-cash": ("firefighting", "cash", "paper"),
    "dagger-paper-rnn-exp": ("firefighting", "rnn-exp", "paper"),
}


def build_case(name: str, seeds: int = 1):
    task, architecture, preset = CASES[name]
    overrides = dagger.PRESETS[preset](task, architecture)
    overrides["run"] = {**overrides["run"], "num_seeds": seeds, "progress": False, "tensorboard": False}
    return build_config("dagger", task, architecture, overrides=overrides)


def _register_with_train_throughput() -> None:
    try:
        import train_throughput  # the sibling script, when this file is imported from benchmarks/
    except ImportError:
        return
    for name in ("dagger-cash", "dagger-rnn-exp"):
        train_throughput.register_case(name)(lambda seeds, name=name: build_case(name, seeds))


def measure_case(name: str, seeds: int = 1, chunk: int = 1, repeats: int = 3) -> dict:
    """Compile time, env-steps/s and gradient-steps/s (all seeds) of one case, and the collect/learn split."""
    config = build_case(name, seeds)
    algorithm = engine.build_algorithm(config)
    start = time.perf_counter()
    states = jax.tree.map(lambda *xs: jnp.stack(xs), *[algorithm.init(k, i) for i, k in
                                                         enumerate(engine.seed_keys(config.run.seed, seeds))])
    jax.block_until_ready(states)
    init_s = time.perf_counter() - start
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
    seconds = statistics.median(times) / chunk  # per update (iteration)

    # Collection alone (the β-mixture rollout of one iteration), as its own compiled program.
    beta = jnp.full((seeds,), 0.5)

    def collect_one(state, beta):
        trajectories, _ = algorithm._collect(state.params, beta, state.key, algorithm.rounds_per_iteration,
                                             algorithm.learner_acts, state.train_team)
        return trajectories.expert_actions.sum()

    collect = jax.jit(jax.vmap(collect_one))
    collect(states, beta).block_until_ready()
    start = time.perf_counter()
    collect(states, beta).block_until_ready()
    collect_s = time.perf_counter() - start

    algo = config.algorithm
    return {
        "case": name,
        "seeds": seeds,
        "init_s": init_s,
        "compile_s": compile_s,
        "iteration_s": seconds,
        "env_steps_per_s": algorithm.env_steps_per_update * seeds / seconds,
        "gradient_steps_per_s": algo.updates_per_iteration * seeds / seconds,
        "labelled_states_per_s": algo.updates_per_iteration * algo.batch_size * algorithm.episode_length
        * algorithm.env.num_agents * seeds / seconds,
        "collect_share": collect_s / seconds,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="+", default=["dagger-cash", "dagger-rnn-exp"], choices=list(CASES))
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 3])
    parser.add_argument("--chunk", type=int, default=1, help="iterations per compiled chunk (timed unit)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    print(f"device: {jax.devices()[0].device_kind}")
    print("| case | seeds | init s | compile s | s / iteration | env-steps/s | gradient steps/s | "
          "labelled states/s | collection share |")
    print("|---|---|---|---|---|---|---|---|---|")
    results = []
    for name in args.cases:
        for seeds in args.seeds:
            r = measure_case(name, seeds, args.chunk, args.repeats)
            results.append(r)
            print(f"| {name} | {seeds} | {r['init_s']:.1f} | {r['compile_s']:.1f} | {r['iteration_s']:.2f} | "
                  f"{r['env_steps_per_s']:,.0f} | {r['gradient_steps_per_s']:,.1f} | "
                  f"{r['labelled_states_per_s']:,.0f} | {r['collect_share']:.0%} |", flush=True)
    return results


_register_with_train_throughput()

if __name__ == "__main__":
    main()
