"""Learning benchmark for DAgger: CASH vs RNN-EXP vs RNN-IMP on Firefighting and Mining (CPU preset).

For every task × architecture × protocol it trains ``--seeds`` vmapped seeds with the shared engine and reports the
final greedy in-distribution (training teams) and out-of-distribution (test teams) success, mean ± std over seeds
(ddof=1, as the paper's tables). Protocols:

* ``dagger``: the real algorithm (β = 1 → linear decay, the learner acts with probability 1 − β; cross-entropy);
* ``bc``: the reference's protocol as it actually ran (β ≡ 1, i.e. behaviour cloning, MSE on one-hot labels;
  known_bugs.md #39, #41).

The paper's Table 1 (DAgger rows, which are behaviour cloning with 40M/100M-parameter networks) is printed beside.

Usage::

    .venv/bin/python benchmarks/learning_dagger.py                       # full grid, 3 seeds
    .venv/bin/python benchmarks/learning_dagger.py --tasks firefighting --architectures cash --seeds 2
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from cashmarl.algorithms import dagger
from cashmarl.training import config as config_lib
from cashmarl.training import engine

# Paper Table 1, DAgger rows (policies_and_algorithms.md §14.1): (ID success, OOD success) mean, std.
PAPER = {
    ("firefighting", "cash"): ((1.00, 0.00), (0.92, 0.14)),
    ("firefighting", "rnn-exp"): ((0.17, 0.14), (0.08, 0.14)),
    ("firefighting", "rnn-imp"): ((0.08, 0.14), (0.00, 0.00)),
    ("mining", "cash"): ((0.88, 0.11), (0.83, 0.10)),
    ("mining", "rnn-exp"): ((0.35, 0.10), (0.30, 0.10)),
    ("mining", "rnn-imp"): ((0.00, 0.00), (0.07, 0.08)),
}
PROTOCOLS = {
    "dagger": {},
    "bc": {"beta_schedule": "constant-1", "loss": "mse"},
}


def make_config(task: str, architecture: str, protocol: str, seeds: int, preset: str = "cpu"):
    overrides = dagger.PRESETS[preset](task, architecture)
    overrides["algorithm"] = {**overrides.get("algorithm", {}), **PROTOCOLS[protocol]}
    # Only the final evaluation enters the table (as the paper's: the value at the last logged step).
    overrides["run"] = {**overrides["run"], "num_seeds": seeds, "progress": False, "tensorboard": False,
                        "eval_interval": 0}
    return config_lib.build_config("dagger", task, architecture, overrides=overrides)


def run_one(task, architecture, protocol, seeds, preset="cpu"):
    config = make_config(task, architecture, protocol, seeds, preset)
    start = time.perf_counter()
    result = engine.run(engine.build_algorithm(config), config)
    seconds = time.perf_counter() - start
    metrics = result.final_eval["metrics"]
    last_train = [row for row in result.rows if "train/loss" in row][-1]
    return {
        "task": task, "architecture": architecture, "protocol": protocol, "seeds": seeds, "preset": preset,
        "id_success": metrics["eval_id/success"], "ood_success": metrics["eval_ood/success"],
        "ood_return": metrics["eval_ood/team_return"],
        "final_train_loss": float(last_train["train/final_loss"].mean()),
        "final_train_accuracy": float(last_train["train/accuracy"].mean()),
        "learner_fraction_last_iteration": float(last_train["train/learner_fraction"].mean()),
        "seconds": seconds, "compile_s": result.compile_s,
    }


def format_row(row) -> str:
    ms = lambda m: f"{m['mean']:.2f} ± {m['std']:.2f}"  # noqa: E731
    paper = PAPER.get((row["task"], row["architecture"]))
    paper_text = f"{paper[0][0]:.2f} / {paper[1][0]:.2f}" if paper else "-"
    return (f"| {row['task']} | {row['architecture']} | {row['protocol']} | {ms(row['id_success'])} | "
            f"{ms(row['ood_success'])} | {row['final_train_accuracy']:.3f} | {paper_text} | {row['seconds']:.0f} |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["firefighting", "mining"])
    parser.add_argument("--architectures", nargs="+", default=["cash", "rnn-exp", "rnn-imp"])
    parser.add_argument("--protocols", nargs="+", default=["dagger", "bc"], choices=sorted(PROTOCOLS))
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--preset", default="cpu", choices=sorted(dagger.PRESETS))
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/learning_dagger.json"))
    args = parser.parse_args(argv)

    rows = []
    if args.out.exists():
        rows = json.loads(args.out.read_text())
    done = {(r["task"], r["architecture"], r["protocol"], r["seeds"], r["preset"]) for r in rows}
    print("| task | architecture | protocol | ID success | OOD success | train acc. | paper ID / OOD | s |")
    print("|---|---|---|---|---|---|---|---|")
    for row in rows:
        print(format_row(row))
    for task in args.tasks:
        for architecture in args.architectures:
            for protocol in args.protocols:
                if (task, architecture, protocol, args.seeds, args.preset) in done:
                    continue
                row = run_one(task, architecture, protocol, args.seeds, args.preset)
                rows.append(row)
                print(format_row(row), flush=True)
                args.out.parent.mkdir(parents=True, exist_ok=True)
                args.out.write_text(json.dumps(rows, indent=1))  # after every run: a killed sweep keeps its rows
    return rows


if __name__ == "__main__":
    sys.exit(main() and 0)
