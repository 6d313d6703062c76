"""Learning benchmark: QMIX with CASH vs RNN-EXP vs RNN-IMP on Firefighting and Mining, on a CPU budget.

Trains every (task, architecture) cell with ``--seeds`` seeds for ``--timesteps`` env transitions (same schedule as
``cashmarl quickstart``: ε anneals over the first 25% of the budget) and prints the final greedy in-distribution
(training teams) and out-of-distribution (unseen test teams) success, mean ± std over seeds (ddof 1, as the paper).

    .venv/bin/python benchmarks/learning_qmix.py                          # ~30 min on a 2-core CPU
    .venv/bin/python benchmarks/learning_qmix.py --timesteps 20000 --seeds 2 --tasks firefighting   # smoke run

Paper Table 1 (QMIX, 5e6 steps, 10 seeds): Firefighting ID/OOD — RNN-IMP 0.54/0.49, RNN-EXP 0.97/0.56,
CASH 0.96/0.67; Mining — RNN-IMP 0.79/0.63, RNN-EXP 0.98/0.83, CASH 1.00/0.88.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

PAPER = {
    ("firefighting", "rnn-imp"): (0.54, 0.49), ("firefighting", "rnn-exp"): (0.97, 0.56),
    ("firefighting", "cash"): (0.96, 0.67), ("mining", "rnn-imp"): (0.79, 0.63),
    ("mining", "rnn-exp"): (0.98, 0.83), ("mining", "cash"): (1.00, 0.88),
}


def cell_config(task: str, arch: str, timesteps: int, seeds: int, seeds_per_program: int,
                train_teams: str = "train-reference"):
    from cashmarl.training import config as C

    return C.build_config("qmix", task, arch, overrides={
        "task": {"train_teams": train_teams},
        "algorithm": {"epsilon_anneal_transitions": max(1, int(0.25 * timesteps))},
        "run": {"total_timesteps": timesteps, "num_seeds": seeds, "seeds_per_program": seeds_per_program,
                "eval_interval": max(timesteps // 4, 1), "checkpoint_interval": 0, "progress": False,
                "tensorboard": False},
    })


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=["firefighting", "mining"])
    parser.add_argument("--archs", nargs="+", default=["cash", "rnn-exp", "rnn-imp"])
    parser.add_argument("--timesteps", type=int, default=400_000)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seeds-per-program", type=int, default=0, help="0 = all seeds vmapped together")
    parser.add_argument("--out", default="runs/learning_qmix", help="folder for the runs and results.json")
    parser.add_argument("--train-teams", default="train-reference",
                        help="training teams: train-reference (the paper code's, whose ID column Table 1 reports; "
                             "default) or train (the whole pool; caps Firefighting ID near 0.5)")
    args = parser.parse_args(argv)

    from cashmarl.training import engine

    out = Path(args.out)
    results = []
    for task in args.tasks:
        for arch in args.archs:
            config = cell_config(task, arch, args.timesteps, args.seeds, args.seeds_per_program, args.train_teams)
            start = time.perf_counter()
            result = engine.train_from_config(config, run_dir=out / f"{task}-{arch}", overwrite=True)
            metrics = result.final_eval["metrics"]
            row = {
                "task": task, "arch": arch, "wall_s": time.perf_counter() - start, "compile_s": result.compile_s,
                "id": (metrics["eval_id/success"]["mean"], metrics["eval_id/success"]["std"]),
                "ood": (metrics["eval_ood/success"]["mean"], metrics["eval_ood/success"]["std"]),
            }
            results.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=2))

    print(f"QMIX, {args.timesteps:,} env steps, {args.seeds} seeds (paper: 5M steps, 10 seeds)")
    header = f"{'task':<14}{'arch':<9}{'ID success':>16}{'OOD success':>16}{'paper ID/OOD':>15}{'wall s':>8}"
    print(header)
    print("-" * len(header))
    for r in results:
        paper = PAPER.get((r["task"], r["arch"]))
        print(f"{r['task']:<14}{r['arch']:<9}{r['id'][0]:>9.2f} ± {r['id'][1]:.2f}{r['ood'][0]:>9.2f} ± "
              f"{r['ood'][1]:.2f}{(f'{paper[0]:.2f}/{paper[1]:.2f}' if paper else '-'):>15}{r['wall_s']:>8.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
