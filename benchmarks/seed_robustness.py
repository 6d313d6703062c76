"""Seed robustness: does every seed reach the paper's out-of-distribution success, and how fast?

Trains ``--seeds`` seeds one after another (run.seed = first, first+1, ...), each stopped at the first greedy
evaluation whose success on the paper's unseen test teams reaches the paper's CASH figure for the cell
(``run.stop_metric`` / ``run.stop_at``) or after ``--minutes`` of wall-clock (``run.time_limit_s``; compile
included). Prints per seed: wall time, env steps, final ID / OOD success; then the fraction of seeds that reached
the target and the median time to it.

    .venv/bin/python benchmarks/seed_robustness.py --algo mappo --task mining --arch cash --seeds 10 --minutes 3
    .venv/bin/python benchmarks/seed_robustness.py --algo qmix --task firefighting --preset paper --seeds 5 --minutes 10

Targets (paper Table 1, CASH OOD success): QMIX 0.67 / 0.88, MAPPO 0.68 / 0.83, DAgger 0.92 / 0.83 for
Firefighting / Mining. The default preset is ``cpu`` (docs/learning.md); its ``total_timesteps`` sets the schedules,
``--minutes`` only cuts a run short. The wall-clock of a seed depends on this machine's load: run it on a quiet one.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from cashmarl.io import write_json_atomic  # noqa: E402
from cashmarl.training import config as C  # noqa: E402
from cashmarl.training import engine  # noqa: E402

# Paper Table 1: CASH's OOD success per (algorithm, task).
PAPER_CASH_OOD = {
    ("qmix", "firefighting"): 0.67, ("qmix", "mining"): 0.88,
    ("mappo", "firefighting"): 0.68, ("mappo", "mining"): 0.83,
    ("dagger", "firefighting"): 0.92, ("dagger", "mining"): 0.83,
}


def train_to_target(config, run_dir: Path) -> dict:
    """Trains one config (its ``run.stop_metric`` / ``run.time_limit_s`` decide where it stops) and returns the row
    both seed benchmarks print: reached, wall-clock (compile included), env steps, final ID / OOD success."""
    start = time.perf_counter()
    result = engine.train_from_config(config, run_dir=run_dir, overwrite=True)
    metrics = result.final_eval["metrics"]
    return {"seed": config.run.seed, "reached": bool(result.final_eval["reached_stop_at"]),
            "wall_s": round(time.perf_counter() - start, 1), "run_s": round(result.final_eval["wall_s"], 1),
            "compile_s": round(result.compile_s, 1), "env_steps": result.final_eval["env_steps"],
            "id": metrics["eval_id/success"]["mean"], "ood": metrics["eval_ood/success"]["mean"]}


def print_seed_rows(rows: list[dict]) -> None:
    """The per-seed table both seed benchmarks print under their heading, one line per :func:`train_to_target` row."""
    header = f"{'seed':>4}{'reached':>9}{'env steps':>12}{'wall s':>9}{'compile s':>11}{'ID':>7}{'OOD':>7}"
    print(header)
    print("-" * len(header))
    for r in rows:
        print(f"{r['seed']:>4}{str(r['reached']):>9}{r['env_steps']:>12,}{r['wall_s']:>9.0f}"
              f"{r['compile_s']:>11.1f}{r['id']:>7.2f}{r['ood']:>7.2f}")


def median(values: list[float]) -> float:
    ordered = sorted(values)
    mid = len(ordered) // 2
    return ordered[mid] if len(ordered) % 2 else 0.5 * (ordered[mid - 1] + ordered[mid])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=["qmix", "mappo", "dagger"], default="mappo")
    parser.add_argument("--task", choices=["firefighting", "mining"], default="mining")
    parser.add_argument("--arch", default="cash")
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--minutes", type=float, default=3.0, help="wall-clock limit per seed")
    parser.add_argument("--target", type=float, default=None, help="OOD success to reach; default the paper's")
    parser.add_argument("--eval-episodes", type=int, default=None, help="per team set; default the preset's")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--out", default="runs/seed_robustness")
    args = parser.parse_args(argv)

    target = PAPER_CASH_OOD[(args.algo, args.task)] if args.target is None else args.target
    run = {"num_seeds": 1, "progress": False, "tensorboard": False, "checkpoint_interval": 0,
           "stop_metric": "eval_ood/success", "stop_at": target, "time_limit_s": 60.0 * args.minutes}
    if args.eval_episodes:
        run["eval_episodes"] = args.eval_episodes
    overrides = C.deep_merge({"run": run}, C.parse_overrides(args.overrides))
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        config = C.build_config(args.algo, args.task, args.arch, preset_name=args.preset,
                                overrides=C.deep_merge(overrides, {"run": {"seed": seed}}))
        row = train_to_target(config, Path(args.out) / f"{args.algo}-{args.task}-{args.arch}-{args.preset}-s{seed}")
        rows.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)

    print(f"{args.algo.upper()} {args.arch} {args.task}, preset {args.preset}: target OOD success >= {target:.2f} "
          f"(paper CASH), limit {args.minutes:g} min per seed{'; ' + ' '.join(args.overrides) if args.overrides else ''}")
    print_seed_rows(rows)
    reached = [r["wall_s"] for r in rows if r["reached"]]
    print(f"reached the target: {len(reached)}/{len(rows)} seeds"
          + (f"; median time to it {median(reached):.0f} s" if reached else ""))
    write_json_atomic(Path(args.out) / f"{args.algo}-{args.task}-{args.arch}-{args.preset}.json", rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
