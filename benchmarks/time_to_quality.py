"""Time to quality: wall-clock until a trained policy first reaches the paper's out-of-distribution success.

Trains one seed at a time (``--seeds`` independent runs, run.seed = 0, 1, ...) with ``run.stop_metric`` set, so each
run stops at the first greedy evaluation whose success on the unseen test teams reaches ``--target``. The time counts
everything a user waits for after start-up: compilation, training and the periodic evaluations.

    .venv/bin/python benchmarks/time_to_quality.py --algo qmix              # QMIX CASH Firefighting, target 0.67
    .venv/bin/python benchmarks/time_to_quality.py --algo mappo             # MAPPO CASH Firefighting, target 0.68
    .venv/bin/python benchmarks/time_to_quality.py --algo qmix --set algorithm.num_envs=16   # another configuration

The targets are the paper's Table 1 means over 10 seeds (QMIX 0.67 at 5M steps, MAPPO 0.68 at 10M). The reference's
wall-clock on this 2-core CPU at its own configuration: QMIX 5M steps at ≈ 2.9k env-steps/s after an 83 s compile
(≈ 30 min per seed), MAPPO 10M steps at ≈ 2.4k env-steps/s after a 60 s compile (≈ 70 min). The runs train on the
reference's training distribution (``task.train_teams=train-reference``) so that the ID column is comparable too.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from cashmarl.training import config as C  # noqa: E402
from seed_robustness import PAPER_CASH_OOD, train_to_target  # noqa: E402  (this folder is on sys.path)

# algo -> (reference env steps, reference env-steps/s, reference compile s)
REFERENCE = {"qmix": (5_000_000, 2900, 83), "mappo": (10_000_000, 2400, 60)}
BUDGET = {"qmix": 5_000_000, "mappo": 10_000_000}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=["qmix", "mappo"], default="qmix")
    parser.add_argument("--task", choices=["firefighting", "mining"], default="firefighting")
    parser.add_argument("--arch", default="cash")
    parser.add_argument("--target", type=float, default=None, help="OOD success to reach; default the paper's")
    parser.add_argument("--timesteps", type=float, default=None,
                        help="budget per run (LR and exploration schedules follow it); default the paper's")
    parser.add_argument("--seeds", type=int, default=3, help="independent one-seed runs")
    parser.add_argument("--first-seed", type=int, default=0, help="run.seed of the first run (then +1, +2, ...)")
    parser.add_argument("--eval-interval", type=int, default=250_000)
    parser.add_argument("--eval-episodes", type=int, default=128, help="per team set (a 0.67 needs a tight estimate)")
    parser.add_argument("--train-teams", default="train-reference")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="any config override, as for cashmarl train (repeatable)")
    parser.add_argument("--out", default="runs/time_to_quality")
    args = parser.parse_args(argv)

    paper_ood = PAPER_CASH_OOD[(args.algo, args.task)]
    ref_steps, ref_rate, ref_compile = REFERENCE[args.algo]
    target = paper_ood if args.target is None else args.target
    reference_s = ref_steps / ref_rate + ref_compile
    timesteps = int(args.timesteps or BUDGET[args.algo])
    overrides = C.parse_overrides(args.overrides)
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        config = C.build_config(args.algo, args.task, args.arch, overrides=C.deep_merge({
            "task": {"train_teams": args.train_teams},
            "run": {"total_timesteps": timesteps, "num_seeds": 1, "seed": seed, "eval_interval": args.eval_interval,
                    "eval_episodes": args.eval_episodes, "checkpoint_interval": 0, "progress": False,
                    "tensorboard": False, "stop_metric": "eval_ood/success", "stop_at": target},
        }, overrides))
        row = train_to_target(config, Path(args.out) / f"{args.algo}-{args.task}-{args.arch}-s{seed}")
        rows.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)

    print(f"time to {args.algo.upper()} {args.arch} {args.task} OOD success >= {target:.2f} (greedy, "
          f"{args.eval_episodes} episodes per team set, evaluated every {args.eval_interval:,} env steps; budget "
          f"{timesteps:,}{'; ' + ' '.join(args.overrides) if args.overrides else ''})")
    header = f"{'seed':>4}{'reached':>9}{'env steps':>12}{'wall s':>9}{'compile s':>11}{'ID':>7}{'OOD':>7}{'vs ref':>9}"
    print(header)
    print("-" * len(header))
    for r in rows:
        print(f"{r['seed']:>4}{str(r['reached']):>9}{r['env_steps']:>12,}{r['wall_s']:>9.0f}{r['compile_s']:>11.1f}"
              f"{r['id']:>7.2f}{r['ood']:>7.2f}{reference_s / r['wall_s']:>8.1f}x")
    reached = [r["wall_s"] for r in rows if r["reached"]]
    print(f"reached in {len(reached)}/{len(rows)} runs"
          + (f"; median {sorted(reached)[len(reached) // 2]:.0f} s" if reached else "")
          + f"; the reference's wall-clock for its {ref_steps / 1e6:.0f}M steps: {reference_s:.0f} s "
          f"(target <= {reference_s / 5:.0f} s)")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / f"{args.algo}-{args.task}-{args.arch}.json").write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
