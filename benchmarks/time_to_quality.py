"""Time to quality: wall-clock until a trained policy first reaches the paper's out-of-distribution success.

For every Table-1 cell asked for (``--cells``, algorithm:task, CASH by default), trains ``--seeds`` independent one-seed
runs (run.seed = first, first+1, ...) with ``run.stop_metric`` set, so each run stops at the first greedy evaluation
whose success on the paper's unseen test teams reaches the paper's CASH figure for the cell. The time counts
everything a user waits for after start-up: compilation, training and the periodic evaluations. Per cell it prints
the median over seeds (a seed that never reaches the target counts as slower than every seed that does) next to the
reference code's wall-clock for its own budget, and the ratio; the goal is >= 10x shorter in every cell.

    .venv/bin/python benchmarks/time_to_quality.py                          # 4 cells x 5 seeds, cpu presets
    .venv/bin/python benchmarks/time_to_quality.py --cells mappo:mining --seeds 5
    .venv/bin/python benchmarks/time_to_quality.py --cells qmix:firefighting --preset paper --set algorithm.num_envs=16

The targets are the paper's Table 1 CASH means over 10 seeds (seed_robustness.PAPER_CASH_OOD). The reference's
wall-clock is its budget (QMIX 5M, MAPPO 10M env steps) at its like-for-like steady rate plus its compile time, both
read from ``reference_throughput.yaml`` and printed with their conditions (the rates were measured on
Firefighting; Mining cells use the same rates). The runs train on the reference's training distribution
(``task.train_teams=train-reference``) so that the ID column is comparable too.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from cashmarl.training import config as C  # noqa: E402
import reference_figures  # noqa: E402  (this folder is on sys.path)
from seed_robustness import PAPER_CASH_OOD, print_seed_rows, train_to_target  # noqa: E402

GOAL = 10.0  # times shorter than the reference's wall-clock, in every cell
DEFAULT_CELLS = ("qmix:firefighting", "qmix:mining", "mappo:firefighting", "mappo:mining")


def median_time_to_target(rows: list[dict]) -> float:
    """Median wall-clock over seeds; a seed that never reached the target counts as infinitely slow."""
    times = sorted(r["wall_s"] if r["reached"] else float("inf") for r in rows)
    mid = len(times) // 2
    return times[mid] if len(times) % 2 else 0.5 * (times[mid - 1] + times[mid])


def cell_summary(algo: str, task: str, rows: list[dict], reference: dict) -> str:
    """One line per cell: median time to target, the reference's wall-clock and the ratio, with its conditions."""
    ref = reference_figures.time_to_quality_reference(reference, algo)
    med = median_time_to_target(rows)
    reached = sum(r["reached"] for r in rows)
    ratio = ref["wall_s"] / med if med != float("inf") else 0.0
    verdict = "meets" if ratio >= GOAL else "misses"
    median_text = f"{med:,.0f} s" if med != float("inf") else "not reached by the median seed"
    return (f"{algo}:{task}: reached {reached}/{len(rows)} seeds; median {median_text} vs the reference's "
            f"{ref['wall_s']:,.0f} s = {ratio:.1f}x shorter ({verdict} the {GOAL:g}x goal)  ({ref['condition']})")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cells", nargs="+", default=list(DEFAULT_CELLS), metavar="ALGO:TASK",
                        help="Table-1 cells: qmix or mappo, firefighting or mining")
    parser.add_argument("--arch", default="cash")
    parser.add_argument("--preset", default="cpu", help="network/algorithm preset (cpu: docs/learning.md)")
    parser.add_argument("--target", type=float, default=None, help="OOD success to reach; default the paper's")
    parser.add_argument("--timesteps", type=float, default=None,
                        help="budget per run (LR and exploration schedules follow it); default the preset's")
    parser.add_argument("--seeds", type=int, default=5, help="independent one-seed runs per cell")
    parser.add_argument("--first-seed", type=int, default=0, help="run.seed of the first run (then +1, +2, ...)")
    parser.add_argument("--eval-interval", type=int, default=100_000)
    parser.add_argument("--eval-episodes", type=int, default=128, help="per team set (a 0.67 needs a tight estimate)")
    parser.add_argument("--train-teams", default="train-reference")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="any config override, as for cashmarl train (repeatable)")
    parser.add_argument("--out", default="runs/time_to_quality")
    args = parser.parse_args(argv)

    reference = reference_figures.load()
    cells = []
    for cell in args.cells:
        algo, _, task = cell.partition(":")
        if (algo, task) not in PAPER_CASH_OOD or algo == "dagger":
            parser.error(f"--cells {cell!r}: expected qmix or mappo : firefighting or mining")
        cells.append((algo, task))
    overrides = C.parse_overrides(args.overrides)
    summaries = []
    for algo, task in cells:
        target = PAPER_CASH_OOD[(algo, task)] if args.target is None else args.target
        run = {"num_seeds": 1, "eval_interval": args.eval_interval, "eval_episodes": args.eval_episodes,
               "checkpoint_interval": 0, "progress": False, "tensorboard": False,
               "stop_metric": "eval_ood/success", "stop_at": target}
        if args.timesteps:
            run["total_timesteps"] = int(args.timesteps)
        rows = []
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            config = C.build_config(algo, task, args.arch, preset_name=args.preset, overrides=C.deep_merge({
                "task": {"train_teams": args.train_teams}, "run": {**run, "seed": seed}}, overrides))
            row = train_to_target(config, Path(args.out) / f"{algo}-{task}-{args.arch}-{args.preset}-s{seed}")
            rows.append(row)
            print(json.dumps({"algo": algo, "task": task, **row}), file=sys.stderr, flush=True)

        print(f"\ntime to {algo.upper()} {args.arch} {task} OOD success >= {target:.2f} (preset {args.preset}, "
              f"budget {config.run.total_timesteps:,}; greedy, {args.eval_episodes} episodes per team set every "
              f"{args.eval_interval:,} env steps{'; ' + ' '.join(args.overrides) if args.overrides else ''})")
        print_seed_rows(rows)
        summaries.append(cell_summary(algo, task, rows, reference))
        print(summaries[-1])
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{algo}-{task}-{args.arch}-{args.preset}.json").write_text(json.dumps(rows, indent=2) + "\n")
    print("\nper cell (median over seeds vs the reference's wall-clock for its own budget):")
    print("\n".join(summaries))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
