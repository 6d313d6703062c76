"""``cashmarl reproduce <experiment> --budget smoke|cpu|paper --out DIR``: a paper experiment end to end.

For every cell of the experiment's grid (:mod:`cashmarl.experiments.grids`) it trains one run folder
``DIR/runs/<algo>-<task>-<variant>/`` with the engine (all seeds in one folder), evaluates its final checkpoint
greedily on the training (ID) and test (OOD) teams with :mod:`cashmarl.evaluation.evaluate` (task metrics and SND on
the same rollouts), and writes

* ``DIR/<experiment>.md`` — the table laid out like the paper's (rows algorithm x architecture, columns task x
  metric; mean ± std over seeds with ddof=1 and a 95% bootstrap interval of the mean), the parameter-count table
  and notes;
* ``DIR/<experiment>.csv`` — the same table, machine-readable; ``DIR/<experiment>_params.csv`` — parameter counts;
* ``DIR/<experiment>_<algo>_<task>_curves.png`` — learning curves from the runs' ``metrics.csv`` (band = ± std over
  seeds) and ``DIR/<experiment>_params.png`` — parameter counts;
* ``DIR/evals/<cell>.json`` — each cell's evaluation (reused while the run's checkpoint is unchanged).

Resumable: a run folder with ``final_eval.json`` is reused as it is, a partial one (killed) is resumed from its
newest checkpoint, a missing one is trained; a folder holding a run of another config is an error (one line).
Every report file is written atomically; nothing is written before the arguments have been checked.

References:
  docs/experiments.md (table numbers: the final evaluation, mean ± std over seeds, ddof=1; figures);
  docs/deviations.md, ref. §H.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Callable

from cashmarl.experiments import grids
from cashmarl.io import atomic_write_text, check_output_dir, write_json_atomic

__all__ = ["ReproduceResult", "reproduce", "prepare"]


@dataclasses.dataclass
class ReproduceResult:
    """What :func:`reproduce` did: the files it wrote and, per cell, ``"trained"``, ``"resumed"`` or ``"reused"``."""

    files: list
    actions: dict
    records: list


def _log_default(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def prepare(experiment: str, budget: str, out, *, algorithms=None, tasks=None, variants=None, seeds=None):
    """Checks every argument and builds every config, before anything is written. Returns
    ``(experiment, [(cell, config)], out path)``; raises a one-line ValueError."""
    spec = grids.get_experiment(experiment)
    grids.check_budget(budget)
    out = Path(out)
    if not out.exists() and not (out.parent if str(out.parent) else Path(".")).is_dir():
        raise ValueError(f"--out {str(out)!r}: parent directory {str(out.parent)!r} does not exist")
    check_output_dir(out, what="--out")
    cells = grids.select_cells(spec, budget, algorithms=algorithms, tasks=tasks, variants=variants)
    from cashmarl.training import config as config_lib

    available = config_lib.available_algorithms()
    missing = sorted({c.algo for c in cells if c.algo not in available})
    if missing:
        raise ValueError(f"algorithm {missing[0]!r} is not available in this installation; available: "
                         f"{', '.join(available)}")
    planned = [(cell, grids.train_config(cell, budget, num_seeds=seeds)) for cell in cells]
    for cell, config in planned:
        run_dir = out / "runs" / cell.name
        if (run_dir / "config.yaml").exists():
            from cashmarl.training import rundir as rundir_lib

            _, existing = rundir_lib.open_existing(run_dir)
            if existing != config:
                raise ValueError(
                    f"{run_dir} holds a run with a different config (another budget or --seeds?); delete it or "
                    "choose another --out"
                )
    return spec, planned, out


def _train_or_reuse(cell, config, run_dir: Path, log) -> str:
    from cashmarl.training import engine

    if (run_dir / "final_eval.json").exists():
        log(f"{cell.name}: finished run found, reusing it")
        return "reused"
    if (run_dir / "config.yaml").exists():
        log(f"{cell.name}: partial run found, resuming it")
        engine.resume(run_dir, log=log)
        return "resumed"
    log(f"{cell.name}: training ({config.run.total_timesteps:,} env steps x {config.run.num_seeds} seeds)")
    engine.train_from_config(config, run_dir=run_dir, log=log)
    return "trained"


def _evaluate_cell(cell, run_dir: Path, eval_path: Path, episodes: int, team_sets: tuple[str, ...], log) -> dict:
    """``{"params": int, "update": int, "evals": {team set: summary}}``, cached in ``eval_path``."""
    from cashmarl.evaluation import evaluate as evaluate_lib
    from cashmarl.networks.params import count_params

    trained = evaluate_lib.load_run(run_dir)
    if eval_path.exists():
        try:
            cached = json.loads(eval_path.read_text())
        except (OSError, json.JSONDecodeError):
            cached = None
        if (cached and cached.get("update") == trained.update and cached.get("episodes") == episodes
                and set(team_sets) <= set(cached.get("evals", {}))):
            return cached
    log(f"{cell.name}: evaluating on {' and '.join(team_sets)} teams ({episodes} episodes per seed)")
    cache: dict = {}
    evals = {}
    for team_set in team_sets:
        result = evaluate_lib.evaluate_trained(trained, team_set, episodes=episodes, cache=cache)
        evals[team_set] = result.summary()
    record = {
        "cell": cell.name,
        "update": trained.update,
        "env_steps": trained.env_steps,
        "episodes": episodes,
        "params": count_params(trained.seed_params(0)),
        "evals": evals,
    }
    write_json_atomic(eval_path, record)
    return record


def _curve_rows(cell, metrics_path: Path, columns: tuple[str, ...]) -> list[dict]:
    """Tidy rows ``{architecture, seed, timestep, metric, value}`` from a run's metrics.csv (wide, per seed)."""
    if not metrics_path.exists():
        return []
    rows = []
    with open(metrics_path, newline="") as handle:
        for line in csv.DictReader(handle):
            for column in columns:
                raw = line.get(column, "")
                if raw in ("", None):
                    continue
                value = float(raw)
                if math.isnan(value):
                    continue
                rows.append({"architecture": cell.variant.label, "seed": int(line["seed"]),
                             "timestep": float(line["env_steps"]), "metric": column, "value": value})
    return rows


_CURVE_LABELS = {
    "train/team_return": "Training return",
    "eval_ood/success": "Success (test teams)",
    "eval_id/success": "Success (training teams)",
    "eval_ood/snd": "SND (test teams)",
    "eval_id/snd": "SND (training teams)",
    "eval_ood/team_return": "Return (test teams)",
}


def _markdown_report(spec, budget, planned, table, params_rows, notes, files) -> str:
    from cashmarl.evaluation.stats import table_to_markdown

    first = planned[0][1]
    lines = [
        f"# {spec.title}",
        "",
        f"`cashmarl reproduce {spec.name} --budget {budget}`: {len(planned)} configuration(s), "
        f"{first.run.num_seeds} seed(s) each, {grids.eval_episodes(budget)} greedy episodes per seed and team set. "
        f"{spec.note}",
        "",
        table_to_markdown(table, decimals=2, with_interval=True),
        "## Learnable parameters (agent network)",
        "",
        "| Algorithm | Task | Architecture | Parameters |",
        "|---|---|---|---|",
    ]
    lines += [f"| {r['algorithm']} | {r['task']} | {r['architecture']} | {r['params']:,} |" for r in params_rows]
    lines += ["", "## Notes", ""] + [f"* {note}" for note in notes]
    lines += ["", "## Files", ""] + [f"* `{Path(f).name}`" for f in files]
    return "\n".join(lines) + "\n"


def reproduce(
    experiment: str,
    budget: str,
    out,
    *,
    algorithms=None,
    tasks=None,
    variants=None,
    seeds: int | None = None,
    log: Callable[[str], None] | None = None,
) -> ReproduceResult:
    """Runs (or reuses) every cell of ``experiment`` under ``budget`` into ``out`` and writes the report.

    ``algorithms``/``tasks``/``variants`` select part of the grid (names as in :mod:`~cashmarl.experiments.grids`);
    ``seeds`` overrides the budget's number of seeds. Raises a one-line ValueError for bad arguments (nothing is
    written then).
    """
    from cashmarl.evaluation import plots, stats

    log = log or _log_default
    spec, planned, out = prepare(experiment, budget, out, algorithms=algorithms, tasks=tasks, variants=variants,
                                 seeds=seeds)
    episodes = grids.eval_episodes(budget)
    team_sets = tuple(dict.fromkeys(grids.METRICS[m][0] for m in spec.metrics))
    (out / "runs").mkdir(parents=True, exist_ok=True)
    (out / "evals").mkdir(exist_ok=True)

    actions, records, params_rows, curve_rows, notes = {}, [], [], {}, []
    for number, (cell, config) in enumerate(planned, 1):
        log(f"[{number}/{len(planned)}] {cell.name}")
        run_dir = out / "runs" / cell.name
        actions[cell.name] = _train_or_reuse(cell, config, run_dir, log)
        evaluation = _evaluate_cell(cell, run_dir, out / "evals" / f"{cell.name}.json", episodes, team_sets, log)
        algorithm, task = grids.ALGORITHM_LABELS[cell.algo], grids.TASK_LABELS[cell.task]
        for column in spec.metrics:
            team_set, metric = grids.METRICS[column]
            for seed, value in enumerate(evaluation["evals"][team_set]["metrics"][metric]["per_seed"]):
                if value is None:
                    continue
                records.append({"algorithm": algorithm, "architecture": cell.variant.label, "task": task,
                                "metric": column, "seed": seed, "value": value})
        params_rows.append({"algorithm": algorithm, "task": task, "architecture": cell.variant.label,
                            "params": int(evaluation["params"])})
        curve_rows.setdefault((cell.algo, cell.task), []).extend(
            _curve_rows(cell, run_dir / "metrics.csv", spec.curves)
        )

    # (a) the table, laid out like the paper's
    row_order = [(grids.ALGORITHM_LABELS[a], grids.VARIANTS[v].label) for a in spec.algorithms for v in spec.variants]
    column_order = [(grids.TASK_LABELS[t], m) for t in spec.tasks for m in spec.metrics]
    present_rows = {(r["algorithm"], r["architecture"]) for r in records}
    present_columns = {(r["task"], r["metric"]) for r in records}
    table = stats.build_table(
        records,
        row_keys=("algorithm", "architecture"),
        column_keys=("task", "metric"),
        row_header=("Algorithm", "Architecture"),
        row_order=[r for r in row_order if r in present_rows],
        column_order=[c for c in column_order if c in present_columns],
    )
    files = []

    # (b) learning curves
    for (algo, task), rows in curve_rows.items():
        present = [c for c in spec.curves if any(r["metric"] == c for r in rows)]
        absent = [c for c in spec.curves if c not in present]
        if absent:
            notes.append(f"{grids.ALGORITHM_LABELS[algo]} {grids.TASK_LABELS[task]}: no "
                         f"{', '.join(absent)} in the runs' metrics.csv, so no curve for it")
        if not present:
            continue
        path = out / f"{spec.name}_{algo}_{task}_curves.png"
        plots.plot_learning_curves(
            rows, path, metrics=present, metric_labels=_CURVE_LABELS,
            architecture_order=[grids.VARIANTS[v].label for v in spec.variants],
            title=f"{grids.ALGORITHM_LABELS[algo]} — {grids.TASK_LABELS[task]}", x_label="Env steps",
        )
        files.append(path)

    # (c) parameter counts
    counts: dict = {}
    for row in params_rows:
        counts.setdefault(f"{row['algorithm']} {row['task']}", {})[row["architecture"]] = row["params"]
    params_png = plots.plot_parameter_counts(counts, out / f"{spec.name}_params.png")
    files.append(params_png)
    params_csv = "algorithm,task,architecture,params\n" + "".join(
        f"{r['algorithm']},{r['task']},{r['architecture']},{r['params']}\n" for r in params_rows
    )
    files.append(atomic_write_text(out / f"{spec.name}_params.csv", params_csv))

    if budget == "smoke":
        notes.append("smoke budget: tiny networks and one or two updates; the numbers only show that the pipeline works")
    reused = [name for name, action in actions.items() if action == "reused"]
    if reused:
        notes.append(f"reused finished runs: {', '.join(reused)}")
    csv_path = atomic_write_text(out / f"{spec.name}.csv", stats.table_to_csv(table))
    md_path = out / f"{spec.name}.md"
    files = [md_path, csv_path] + files
    atomic_write_text(md_path, _markdown_report(spec, budget, planned, table, params_rows, notes, files))
    log(f"wrote {md_path}")
    return ReproduceResult(files=[Path(f) for f in files], actions=actions, records=records)
