"""Ablation over seeds: the same cell trained with several named variants, every seed reported.

Each variant is a name and a list of config overrides; all its seeds share one compiled program (seeds vmapped).
Success is measured greedily on the training teams (ID) and on *validation* teams (``teams="validation"``: fresh
draws of the paper's test-team generator), never on the paper's test table, which stays the final
out-of-distribution check. Every result is appended as one JSON line to ``--out`` (the rows of docs/learning.md).

    .venv/bin/python benchmarks/ablation.py --algo mappo --task mining --seeds 5 --timesteps 320000 \\
        --variant paper= --variant vnorm=algorithm.value_normalisation=true
    .venv/bin/python benchmarks/ablation.py --preset cpu --variant cpu=          # the cpu preset as it is

A variant is ``NAME=KEY=VALUE,KEY=VALUE`` (``NAME=`` for no overrides).

``--select METRICS`` trains with checkpoint selection (``run.select_metric``). Its ``eval_val/*`` metrics come from a
*selection* set drawn with the test-team generator under seed 2027 (written to the output folder), so the reported
``val`` numbers stay on teams that chose nothing: e.g. ``--select eval_id/success,eval_val/success``.

The run folders it writes have ``task.test_teams`` set to ``--eval-teams`` (the validation teams by default), so
``cashmarl eval RUN --teams test`` on them evaluates the *validation* teams (the eval table names the file). For the
paper's test table give its file: ``cashmarl eval RUN --teams src/cashmarl/tasks/data/mining_4_test.yaml``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from cashmarl.tasks import generators, teams  # noqa: E402
from cashmarl.training import config as C  # noqa: E402
from cashmarl.training import engine  # noqa: E402


SELECTION_SEED = 2027  # another draw than the shipped validation teams (seed 2026), which report


def parse_variant(text: str) -> tuple[str, dict]:
    name, _, rest = text.partition("=")
    if not name:
        raise SystemExit(f"--variant {text!r}: expected NAME=KEY=VALUE,... (NAME= for none)")
    pairs = [p for p in rest.split(",") if p]
    return name, C.parse_overrides(pairs)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", default="mappo")
    parser.add_argument("--task", default="mining")
    parser.add_argument("--arch", default="cash")
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--timesteps", type=float, default=None,
                        help="env steps per seed (default: the preset's budget, e.g. DAgger's whole iterations)")
    parser.add_argument("--train-teams", default=None,
                        help="training teams (default: the preset's, e.g. train-feasible for Firefighting's cpu)")
    parser.add_argument("--eval-teams", default="validation", help="the OOD-like set (default: validation teams)")
    parser.add_argument("--eval-episodes", type=int, default=64)
    parser.add_argument("--evals", type=int, default=4, help="evaluations during training (curve points)")
    parser.add_argument("--variant", action="append", default=[], help="NAME=KEY=VALUE,... (repeatable)")
    parser.add_argument("--select", default="", help="run.select_metric over ID and a seed-2027 selection set")
    parser.add_argument("--out", default="runs/ablation/results.jsonl")
    args = parser.parse_args(argv)

    variants = [parse_variant(v) for v in (args.variant or ["default="])]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for name, overrides in variants:
        # --timesteps goes in before validation: DAgger checks the budget against the (overridden) iteration size.
        budget = {} if args.timesteps is None else {"run": {"total_timesteps": int(args.timesteps)}}
        preset = C.build_config(args.algo, args.task, args.arch, overrides=C.deep_merge(budget, overrides),
                                preset_name=args.preset)
        timesteps = preset.run.total_timesteps
        run = {"total_timesteps": timesteps, "num_seeds": args.seeds, "seeds_per_program": args.seeds,
               "seed": args.first_seed, "eval_interval": max(1, timesteps // args.evals),
               "eval_episodes": args.eval_episodes, "checkpoint_interval": 0, "progress": False,
               "tensorboard": False}
        task = {"test_teams": args.eval_teams}
        if args.train_teams is not None:
            task["train_teams"] = args.train_teams
        if args.select:
            selection_file = out.parent / f"{args.task}_selection_teams.yaml"
            teams.save_teams(generators.generate_test_like_teams(args.task, 10, seed=SELECTION_SEED), selection_file)
            task["validation_teams"] = str(selection_file)
            run["select_metric"] = args.select
        base = {"task": task, "run": run}
        config = C.apply_overrides(preset, C.deep_merge(base, overrides))  # the variant's own keys win
        start = time.perf_counter()
        result = engine.train_from_config(config, run_dir=out.parent / f"{args.algo}-{args.task}-{args.arch}-{name}",
                                          overwrite=True)
        wall = time.perf_counter() - start
        metrics = result.final_eval["metrics"]
        ids = np.asarray(metrics["eval_id/success"]["per_seed"])
        oods = np.asarray(metrics["eval_ood/success"]["per_seed"])
        curves = {key: [float(np.mean(row[key])) for row in result.rows if key in row]
                  for key in ("eval_id/success", "eval_ood/success")}
        record = {"algo": args.algo, "task": args.task, "arch": args.arch, "preset": args.preset, "variant": name,
                  "overrides": overrides, "timesteps": config.run.total_timesteps, "seeds": list(range(args.first_seed,
                                                                                       args.first_seed + args.seeds)),
                  "id": ids.round(3).tolist(), "val": oods.round(3).tolist(), "wall_s": round(wall, 1),
                  "compile_s": round(result.compile_s, 1), "curves": curves, "eval_teams": args.eval_teams,
                  "select": args.select, "selected_env_steps": result.final_eval.get("selected_env_steps")}
        if args.select:  # the policy after the last update as well, for the with / without selection comparison
            last = [row for row in result.rows if "eval_id/success" in row][-1]
            record["id_last"] = np.asarray(last["eval_id/success"]).round(3).tolist()
            record["val_last"] = np.asarray(last["eval_ood/success"]).round(3).tolist()
        with out.open("a") as handle:
            handle.write(json.dumps(record) + "\n")
        print(f"{name:>24}: ID {ids.mean():.2f} ± {ids.std(ddof=1) if ids.size > 1 else 0:.2f}  "
              f"val {oods.mean():.2f} ± {oods.std(ddof=1) if oods.size > 1 else 0:.2f}  min ID {ids.min():.2f} "
              f"min val {oods.min():.2f}  per seed ID {ids.round(2).tolist()} val {oods.round(2).tolist()}  "
              f"({wall:.0f} s)", flush=True)
        if args.select:
            print(f"{'(last policy)':>24}: ID {np.mean(record['id_last']):.2f}  val {np.mean(record['val_last']):.2f}"
                  f"  per seed ID {record['id_last']} val {record['val_last']}; selected at env steps "
                  f"{record['selected_env_steps']}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
