"""MAPPO learning benchmark: CASH vs RNN-EXP vs RNN-IMP on Firefighting and Mining, ID and OOD success.

Trains every (task, architecture) with the paper's MAPPO preset (16 envs × 50 steps, 4 epochs × 4 minibatches;
CASH 32/16 with a 32-wide critic, RNNs 128) for ``--timesteps`` env steps per seed, then prints the final greedy
evaluation on training teams (ID) and unseen test teams (OOD): success mean ± std over seeds (ddof = 1, as the
paper's tables), next to the paper's Table 1 MAPPO numbers (10e6 steps, 10 seeds).

``--minutes M`` instead splits a wall-clock budget over the runs: each run first measures its own env-steps/s on a
short probe (one chunk) and then trains for as many env steps as its share of the budget allows.

Usage::

    .venv/bin/python benchmarks/learning_mappo.py --minutes 30 --seeds 3           # the ~30 min benchmark
    .venv/bin/python benchmarks/learning_mappo.py --timesteps 16000 --seeds 2      # a smoke run
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from cashmarl.training import engine  # noqa: E402
from cashmarl.training.config import build_config  # noqa: E402

# Paper Table 1, MAPPO (ID success, OOD success), mean ± std over 10 seeds at 10e6 env steps.
PAPER = {
    ("firefighting", "rnn-imp"): ((0.21, 0.20), (0.15, 0.14)),
    ("firefighting", "rnn-exp"): ((0.71, 0.30), (0.43, 0.27)),
    ("firefighting", "cash"): ((0.71, 0.43), (0.68, 0.17)),
    ("mining", "rnn-imp"): ((0.61, 0.24), (0.43, 0.17)),
    ("mining", "rnn-exp"): ((1.00, 0.00), (0.74, 0.11)),
    ("mining", "cash"): ((0.98, 0.04), (0.83, 0.12)),
}
STEPS_PER_UPDATE = 16 * 50


def config_for(task, architecture, timesteps, seeds, eval_episodes, seed, chunk_updates=0,
               train_teams="train-reference"):
    return build_config(
        "mappo",
        task,
        architecture,
        overrides={
            "task": {"train_teams": train_teams},
            "run": {
                "total_timesteps": int(timesteps),
                "num_seeds": seeds,
                "seed": seed,
                "eval_interval": 0,  # evaluate at the start and the end only
                "eval_episodes": eval_episodes,
                "progress": False,
                "tensorboard": False,
                "chunk_updates": chunk_updates,
            }
        },
    )


def probe_steps_per_s(task, architecture, seeds, eval_episodes, seed, probe_updates=20, chunk=5,
                      train_teams="train-reference") -> float:
    """Env-steps/s (all seeds) of training alone: a short run whose metrics.csv times every chunk; the first chunk
    (compile) and the start-up (init, evaluation compile) are left out."""
    import tempfile

    from cashmarl.training.logging import read_metrics

    config = config_for(task, architecture, probe_updates * STEPS_PER_UPDATE, seeds, eval_episodes, seed,
                        chunk_updates=chunk, train_teams=train_teams)
    with tempfile.TemporaryDirectory() as folder:
        engine.train_from_config(config, run_dir=Path(folder) / "probe")
        rows = read_metrics(Path(folder) / "probe" / "metrics.csv")
    times = sorted({(int(r["update"]), float(r["wall_time_s"])) for r in rows if int(r["update"]) > 0})
    (first_update, first_time), (last_update, last_time) = times[0], times[-1]
    return (last_update - first_update) * STEPS_PER_UPDATE * seeds / max(last_time - first_time, 1e-6)


def fmt(mean, std):
    return f"{mean:.2f} ± {std:.2f}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", nargs="+", default=["firefighting", "mining"])
    parser.add_argument("--archs", nargs="+", default=["cash", "rnn-exp", "rnn-imp"])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timesteps", type=float, default=None, help="env steps per seed and run")
    parser.add_argument("--minutes", type=float, default=None, help="wall-clock budget for all runs together")
    parser.add_argument("--eval-episodes", type=int, default=32)
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    parser.add_argument("--train-teams", default="train-reference",
                        help="training teams: train-reference (the paper code's, whose ID column Table 1 reports; "
                             "default) or train (the whole pool; caps Firefighting ID near 0.5)")
    args = parser.parse_args(argv)
    if (args.timesteps is None) == (args.minutes is None):
        parser.error("give exactly one of --timesteps and --minutes")

    runs = [(task, arch) for task in args.tasks for arch in args.archs]
    results = []
    print("| task | arch | env steps/seed | wall s | ID success | OOD success | paper ID | paper OOD |")
    print("|---|---|---|---|---|---|---|---|", flush=True)
    for task, arch in runs:
        start = time.perf_counter()
        if args.minutes is not None:
            rate = probe_steps_per_s(task, arch, args.seeds, args.eval_episodes, args.seed,
                                     train_teams=args.train_teams)
            remaining = args.minutes * 60 / len(runs) - (time.perf_counter() - start)
            # keep ~25% for compile and evaluation of the real run
            timesteps = max(STEPS_PER_UPDATE, int(0.75 * remaining * rate / args.seeds))
        else:
            timesteps = int(args.timesteps)
        timesteps = max(STEPS_PER_UPDATE, timesteps // STEPS_PER_UPDATE * STEPS_PER_UPDATE)
        config = config_for(task, arch, timesteps, args.seeds, args.eval_episodes, args.seed,
                            train_teams=args.train_teams)
        result = engine.train_from_config(config)
        metrics = result.final_eval["metrics"]
        id_s, ood_s = metrics["eval_id/success"], metrics["eval_ood/success"]
        paper_id, paper_ood = PAPER.get((task, arch), ((float("nan"),) * 2,) * 2)
        wall = time.perf_counter() - start
        print(
            f"| {task} | {arch} | {timesteps:,} | {wall:.0f} | {fmt(id_s['mean'], id_s['std'])} | "
            f"{fmt(ood_s['mean'], ood_s['std'])} | {fmt(*paper_id)} | {fmt(*paper_ood)} |",
            flush=True,
        )
        results.append({"task": task, "architecture": arch, "timesteps": timesteps, "wall_s": wall,
                        "seeds": args.seeds, "eval_id/success": id_s, "eval_ood/success": ood_s,
                        "compile_s": result.compile_s})
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return results


if __name__ == "__main__":
    main()
