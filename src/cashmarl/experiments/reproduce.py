"""``cashmarl reproduce <experiment> --budget smoke|cpu|paper --out DIR``: a paper experiment end to end.

For every cell of the experiment's grid (:mod:`cashmarl.experiments.grids`) it trains one run folder
``DIR/runs/<algo>-<task>-<variant>/`` with the engine (all seeds in one folder), evaluates its final checkpoint
greedily under each of the experiment's conditions (:data:`~cashmarl.experiments.grids.CONDITIONS`: the training
(ID) or test (OOD) teams, a team of 12, an online capability change) with :mod:`cashmarl.evaluation.evaluate` (task
metrics and SND on the same rollouts), and writes

* ``DIR/<experiment>.md`` — the table laid out like the paper's (e.g. rows algorithm x architecture, columns task x
  metric; mean ± std over seeds with ddof=1 and a 95% bootstrap interval of the mean), the paper's numbers beside
  ours where the experiment records them and, in words, where the paper's ordering of the architectures holds; the
  parameter-count table and notes;
* ``DIR/<experiment>.csv`` — the same table, machine-readable; ``DIR/<experiment>_params.csv`` — parameter counts;
* ``DIR/<experiment>_<algo>_<task>_curves.png`` — learning curves from the runs' ``metrics.csv`` (band = ± std over
  seeds) and ``DIR/<experiment>_params.png`` — parameter counts;
* ``DIR/evals/<cell>.json`` — each cell's evaluation (reused while the run's checkpoint is unchanged), with the
  run's config, the commit that finished it and its learning curves (thinned to :data:`CURVE_POINTS` per seed).

Resumable: a run folder with ``final_eval.json`` is reused as it is, a partial one (killed) is resumed from its
newest checkpoint, a missing one is trained; a folder holding a run of another config is an error (one line). A cell
whose run folder is not here but whose ``evals/<cell>.json`` records a finished run of the same config is reused
from that record: ``DIR`` without ``DIR/runs/`` (what is committed of it) resumes on another machine, training only
the cells it lacks. Configs that differ only in what a run logs or in its checkpoint cadence (``NON_RESULT_FIELDS``,
e.g. ``run.eval_snd``, ``run.checkpoint_interval``) count as the same; a partial run resumes with the budget's values
of those fields.
Every report file is written atomically; nothing is written before the arguments have been checked.

References:
  docs/experiments.md (table numbers: the final evaluation, mean ± std over seeds, ddof=1; figures);
  docs/deviations.md, ref. §H.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from cashmarl.experiments import grids
from cashmarl.io import atomic_write_text, check_output_dir, source_revision, write_json_atomic

__all__ = ["ReproduceResult", "reproduce", "prepare"]


@dataclasses.dataclass
class ReproduceResult:
    """What :func:`reproduce` did: the files it wrote and, per cell, ``"trained"``, ``"resumed"``, ``"reused"`` (its
    finished run folder) or ``"recorded"`` (its evaluation record alone, :func:`_published`)."""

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
            differences = config_lib.result_differences(config_lib.to_dict(existing), config_lib.to_dict(config))
            if differences:  # a run that differs only in what it logs or its checkpoint cadence is the same result
                key, had, wants = differences[0]
                raise ValueError(
                    f"{run_dir} holds a run with a different config ({key}: {had!r} there, {wants!r} now; another "
                    "budget, --seeds or a changed preset); delete it or choose another --out"
                )
    return spec, planned, out


def _final_eval(config, run_dir: Path) -> dict | None:
    """``run_dir``'s ``final_eval.json`` if it holds a run that trained ``config``'s whole budget, else None
    (``engine.finished_eval``)."""
    from cashmarl.training import engine, rundir as rundir_lib

    return engine.finished_eval(rundir_lib.RunDir(run_dir), config)


def _finished(config, run_dir: Path) -> bool:
    return _final_eval(config, run_dir) is not None


def _train_or_reuse(cell, config, run_dir: Path, log) -> str:
    from cashmarl.training import engine

    if _finished(config, run_dir):
        log(f"{cell.name}: finished run found, reusing it")
        return "reused"
    if (run_dir / "config.yaml").exists():
        from cashmarl.training import config as config_lib

        log(f"{cell.name}: partial run found, resuming it")
        # the budget's checkpoint cadence and logging now, e.g. a cadence changed since the run started
        engine.resume(run_dir, log=log, overrides=config_lib.non_result_settings(config))
        return "resumed"
    log(f"{cell.name}: training ({config.run.total_timesteps:,} env steps x {config.run.num_seeds} seeds)")
    engine.train_from_config(config, run_dir=run_dir, log=log)
    return "trained"


def _condition_teams(config, condition: grids.Condition):
    """What ``evaluate_trained`` gets as ``teams`` for a condition: the run's own team set, or for another team size
    the same split at that size (e.g. the 12-robot training sets)."""
    if condition.num_agents is None:
        return condition.teams
    from cashmarl.tasks.teams import resolve_teams

    spec = config.task.train_teams if condition.teams == "train" else config.task.test_teams
    return resolve_teams(spec, config.task.name, condition.num_agents)


def _read_record(eval_path: Path) -> dict | None:
    try:
        record = json.loads(eval_path.read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def _json_form(data):
    return json.loads(json.dumps(data))


def _published(config, eval_path: Path, episodes: int, conditions: tuple[str, ...]) -> dict | None:
    """The cell's evaluation record if it stands for a finished run of ``config`` on its own, without the run
    folder: it names the run's config (the same result as ``config``:
    :func:`~cashmarl.training.config.result_differences`), the whole budget, the same episodes and every condition.
    That is how a report folder resumes on another machine, e.g. from its committed copy in ``docs/results/``
    (run folders and checkpoints are never committed). Else None."""
    record = _read_record(eval_path)
    if record is None:
        return None
    if record.get("episodes") != episodes or not set(conditions) <= set(record.get("evals") or {}):
        return None
    if not isinstance(record.get("env_steps"), int) or record["env_steps"] < config.run.total_timesteps:
        return None
    return record if _records_config(record, config) else None


def _records_config(record: dict, config) -> bool:
    """Whether an evaluation record names a run of ``config`` (the same result:
    :func:`~cashmarl.training.config.result_differences`); False for a record without a readable config."""
    from cashmarl.training import config as config_lib

    if not isinstance(record.get("config"), dict):
        return False
    try:  # a record of an older cashmarl lacks the fields added since: they read as their defaults (old behaviour)
        recorded = _json_form(config_lib.to_dict(config_lib.from_dict(record["config"])))
    except (ValueError, TypeError, KeyError):
        return False
    return not config_lib.result_differences(recorded, _json_form(config_lib.to_dict(config)))


def _run_facts(run_dir: Path, trained, columns: tuple[str, ...]) -> dict:
    """What a cell's evaluation record keeps of its run, so that the record stands for it without the folder: the
    run's config, the commit that finished it and its learning curves (:func:`_curves_of`)."""
    from cashmarl.training import config as config_lib
    from cashmarl.training import engine, rundir as rundir_lib

    final = engine.finished_eval(rundir_lib.RunDir(run_dir), trained.config) or {}
    return {"config": _json_form(config_lib.to_dict(trained.config)), "revision": final.get("revision"),
            "curves": _curves_of(run_dir / "metrics.csv", columns)}


def _evaluate_cell(cell, run_dir: Path, eval_path: Path, episodes: int, conditions: tuple[str, ...], log,
                   curves: tuple[str, ...] = ()) -> dict:
    """``{"params": int, "update": int, "evals": {condition: summary}, "config", "revision", "curves"}``, cached in
    ``eval_path``; an evaluation under a condition already in the file (same checkpoint and episodes) is kept, a
    missing one added. ``curves``: the ``metrics.csv`` columns the record keeps (:func:`_run_facts`)."""
    from cashmarl.evaluation import evaluate as evaluate_lib
    from cashmarl.networks.params import count_params

    trained = evaluate_lib.load_run(run_dir)
    evals: dict = {}
    cached = _read_record(eval_path)
    # The same checkpoint: the same update count, and (in a record that names it) the same config. A run trained
    # again with another config (a changed preset) reaches the same update count and must be evaluated again.
    if (cached and cached.get("update") == trained.update and cached.get("episodes") == episodes
            and ("config" not in cached or _records_config(cached, trained.config))):
        evals = dict(cached.get("evals", {}))
        if set(conditions) <= set(evals):
            if not {"config", "revision", "curves"} <= set(cached):  # a record of an older cashmarl: complete it
                cached = {**cached, **_run_facts(run_dir, trained, curves)}
                write_json_atomic(eval_path, cached)
            return cached
    missing = [name for name in conditions if name not in evals]
    log(f"{cell.name}: evaluating under {', '.join(grids.CONDITIONS[c].label for c in missing)} ({episodes} "
        "episodes per seed)")
    cache: dict = {}  # keyed by team size and capability change too, so ID and OOD teams share one compiled evaluator
    for name in missing:
        condition = grids.CONDITIONS[name]
        result = evaluate_lib.evaluate_trained(trained, _condition_teams(trained.config, condition),
                                               episodes=episodes, cache=cache,
                                               capability_change=condition.capability_change)
        evals[name] = result.summary()
        # Paths relative to the output folder, so that the folder reads the same after it is moved or committed.
        evals[name]["run"] = run_dir.relative_to(eval_path.parent.parent).as_posix()
    record = {
        "cell": cell.name,
        "update": trained.update,
        "env_steps": trained.env_steps,
        "episodes": episodes,
        "params": count_params(trained.network.learnable(trained.seed_params(0))),
        "evals": evals,
        **_run_facts(run_dir, trained, curves),
    }
    write_json_atomic(eval_path, record)
    return record


CURVE_POINTS = 200
"""Points per seed and metric that a cell's record keeps of a learning curve: a longer series (the training return,
logged every update) is averaged over contiguous bins of updates, each bin at its last env step. Evaluation curves
(one point per periodic evaluation) are kept whole. The report plots these points, whether the run folder is here
or not."""


def _thin(points: list) -> list:
    if len(points) <= CURVE_POINTS:
        return points
    bins = np.array_split(np.arange(len(points)), CURVE_POINTS)
    return [[points[b[-1]][0], float(np.mean([points[i][1] for i in b]))] for b in bins]


def _curves_of(metrics_path: Path, columns: tuple[str, ...]) -> dict:
    """``{metric: {seed: [[env_steps, value], ...]}}`` of a run's metrics.csv (wide, per seed), thinned to
    :data:`CURVE_POINTS`; metrics the run did not log are absent."""
    series: dict = {}
    if metrics_path.exists():
        with open(metrics_path, newline="") as handle:
            for line in csv.DictReader(handle):
                for column in columns:
                    raw = line.get(column, "")
                    if raw in ("", None) or math.isnan(value := float(raw)):
                        continue
                    series.setdefault(column, {}).setdefault(line["seed"], []).append([float(line["env_steps"]),
                                                                                        value])
    return {metric: {seed: _thin(points) for seed, points in by_seed.items()} for metric, by_seed in series.items()}


def _curve_rows(cell, curves: dict) -> list[dict]:
    """Tidy rows ``{architecture, seed, timestep, metric, value}`` of a record's curves (:func:`_curves_of`)."""
    return [{"architecture": cell.variant.label, "seed": int(seed), "timestep": timestep, "metric": metric,
             "value": value}
            for metric, by_seed in curves.items() for seed, points in by_seed.items() for timestep, value in points]


_CURVE_LABELS = {
    "train/team_return": "Training return",
    "eval_ood/success": "Success (test teams)",
    "eval_id/success": "Success (training teams)",
    "eval_ood/snd": "SND (test teams)",
    "eval_id/snd": "SND (training teams)",
    "eval_ood/team_return": "Return (test teams)",
    "eval_id/team_return": "Return (training teams)",
    "eval_id/makespan": "Makespan (training teams)",
}

_KEY_HEADERS = {"algorithm": "Algorithm", "task": "Task", "condition": "Condition", "architecture": "Architecture",
                "metric": "Metric"}


def _labels(spec) -> dict:
    """Display labels, in table order, of every record key of ``spec``'s grid."""
    return {
        "algorithm": [grids.ALGORITHM_LABELS[a] for a in spec.algorithms],
        "task": [grids.TASK_LABELS[t] for t in spec.tasks],
        "condition": [grids.CONDITIONS[c].label for c in spec.conditions],
        "architecture": [grids.VARIANTS[v].label for v in spec.variants],
        "metric": list(spec.metrics),
    }


def _paper_cells(spec, table) -> dict:
    """``{(row, column): (mean, std)}``: the paper's numbers at the table's cells (those the table has)."""
    cells = {}
    for (algorithm, condition, task, variant, column), (mean, std) in spec.paper.items():
        record = {"algorithm": grids.ALGORITHM_LABELS[algorithm], "task": grids.TASK_LABELS[task],
                  "condition": grids.CONDITIONS[condition].label, "architecture": grids.VARIANTS[variant].label,
                  "metric": column}
        key = (tuple(record[k] for k in spec.rows), tuple(record[k] for k in spec.columns))
        if key[0] in table.rows and key[1] in table.columns:
            cells[key] = (mean, std)
    return cells


def _order(values: dict, higher_is_better: bool) -> list:
    return sorted(values, key=lambda name: -values[name] if higher_is_better else values[name])


def _order_text(values: dict, higher_is_better: bool) -> str:
    names = _order(values, higher_is_better)
    parts = [names[0]]
    for before, name in zip(names, names[1:]):
        parts.append(("= " if values[name] == values[before] else "> ") + name)
    return " ".join(parts)


def ordering_notes(spec, table) -> list[str]:
    """In words, per table column and row group: the paper's order of the architectures, ours, whether the paper's
    best is also ours, and how many of the paper's pairwise orderings hold (columns with a better direction only).
    """
    if not spec.paper or "architecture" not in spec.rows or "metric" not in spec.columns:
        return []
    reference = _paper_cells(spec, table)
    position = spec.rows.index("architecture")
    groups: dict = {}  # rows that differ only in their architecture
    for row in table.rows:
        groups.setdefault(row[:position] + row[position + 1:], []).append(row)
    notes = []
    for column in table.columns:
        higher = grids.HIGHER_IS_BETTER.get(column[spec.columns.index("metric")])
        if higher is None:
            continue
        for group, rows in groups.items():
            ours = {row[position]: table.cells[(row, column)].mean for row in rows if (row, column) in table.cells}
            paper = {row[position]: reference[(row, column)][0] for row in rows if (row, column) in reference}
            both = sorted(set(ours) & set(paper))
            if len(both) < 2:
                continue
            ours, paper = {n: ours[n] for n in both}, {n: paper[n] for n in both}
            pairs = [(a, b) for a, b in itertools.combinations(both, 2) if paper[a] != paper[b]]
            sign = 1 if higher else -1
            held = sum((sign * (paper[a] - paper[b]) > 0) == (sign * (ours[a] - ours[b]) > 0) for a, b in pairs)
            best_paper = {n for n in both if paper[n] == paper[_order(paper, higher)[0]]}
            best_ours = _order(ours, higher)[0]
            where = " / ".join(list(group) + [" ".join(column)])
            if not pairs:
                verdict = "the paper ties them all"
            elif held == len(pairs):
                verdict = "the paper's ordering holds"
            else:
                verdict = f"the paper's ordering holds for {held} of {len(pairs)} pairs"
            best = (f"the paper's best ({', '.join(sorted(best_paper))}) is ours too" if best_ours in best_paper
                    else f"the paper's best is {', '.join(sorted(best_paper))}, ours {best_ours}")
            notes.append(f"{where} ({'↑' if higher else '↓'}): paper {_order_text(paper, higher)}; ours "
                         f"{_order_text(ours, higher)} — {verdict}; {best}.")
    return notes


def _revision_notes(out: Path, planned) -> list[str]:
    """Which code finished each cell's run (``final_eval.json``'s ``revision``), unless it is the code writing the
    report: a report resumed over several sittings may reuse cells that older commits trained."""
    by_revision: dict[str, list[str]] = {}
    for cell, config in planned:
        final = _final_eval(config, out / "runs" / cell.name) or _read_record(out / "evals" / f"{cell.name}.json")
        revision = (final or {}).get("revision")
        by_revision.setdefault(revision or "an unrecorded commit (before revisions were recorded)", []).append(
            cell.name)
    if list(by_revision) == [source_revision()]:
        return []  # the header's "written by" names it
    return [f"cells trained by {revision}: {', '.join(names)}" for revision, names in by_revision.items()]


def _markdown_report(spec, budget, planned, table, reference, ordering, params_rows, notes, files) -> str:
    from cashmarl.evaluation.stats import table_to_markdown

    first = planned[0][1]
    lines = [
        f"# {spec.title}",
        "",
        f"`cashmarl reproduce {spec.name} --budget {budget}`: {len(planned)} configuration(s), "
        f"{first.run.num_seeds} seed(s) each, {grids.eval_episodes(budget, spec)} greedy episodes per seed and "
        f"evaluation condition. {spec.note}",
        "",
        f"Trained with {', '.join(dict.fromkeys(grids.ALGORITHM_LABELS[cell.algo] for cell, _ in planned))}; report "
        f"written by cashmarl {source_revision()}.",
        "",
        table_to_markdown(table, decimals=2, with_interval=True, reference=reference if spec.paper else None),
    ]
    if ordering:
        lines += ["## Where the paper's ordering holds", "",
                  "Architectures from best to worst by the mean (`A > B`: A is better; `=`: equal), the paper's and "
                  "ours, per column; ties in the paper are not counted as orderings.", ""]
        lines += [f"* {line}" for line in ordering] + [""]
    paper_params = bool(spec.paper_params)
    lines += [
        "## Learnable parameters (agent network)",
        "",
        "| Algorithm | Task | Architecture | Parameters |" + (" Paper |" if paper_params else ""),
        "|---|---|---|---|" + ("---|" if paper_params else ""),
    ]
    for r in params_rows:
        line = f"| {r['algorithm']} | {r['task']} | {r['architecture']} | {r['params']:,} |"
        if paper_params:
            line += f" {r.get('paper') or '–'} |"
        lines.append(line)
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
    finished_only: bool = False,
    log: Callable[[str], None] | None = None,
) -> ReproduceResult:
    """Runs (or reuses) every cell of ``experiment`` under ``budget`` into ``out`` and writes the report.

    ``algorithms``/``tasks``/``variants`` select part of the grid (names as in :mod:`~cashmarl.experiments.grids`);
    ``seeds`` overrides the budget's number of seeds. ``finished_only`` trains nothing: the report covers the cells
    whose runs have finished (evaluating any not yet evaluated) and names the others, e.g. to publish a long run's
    progress while it goes on. Raises a one-line ValueError for bad arguments (nothing is written then).
    """
    from cashmarl.evaluation import plots, stats

    log = log or _log_default
    spec, planned, out = prepare(experiment, budget, out, algorithms=algorithms, tasks=tasks, variants=variants,
                                 seeds=seeds)
    episodes = grids.eval_episodes(budget, spec)
    conditions = grids.experiment_conditions(spec)

    def published(cell, config):  # a finished run folder here wins over a record of one
        if _finished(config, out / "runs" / cell.name):
            return None
        return _published(config, out / "evals" / f"{cell.name}.json", episodes, conditions)

    grid_size, unfinished = len(planned), []
    if finished_only:
        finished = [_finished(config, out / "runs" / cell.name) or published(cell, config) is not None
                    for cell, config in planned]
        unfinished = [cell.name for (cell, _), done in zip(planned, finished) if not done]
        planned = [entry for entry, done in zip(planned, finished) if done]
        if not planned:
            raise ValueError(f"--finished-only: no cell of {spec.name} under budget {budget!r} has finished in "
                             f"{str(out)!r}; run without --finished-only to train them")
    (out / "runs").mkdir(parents=True, exist_ok=True)
    (out / "evals").mkdir(exist_ok=True)

    actions, records, params_rows, curve_rows, notes, no_curves = {}, [], [], {}, [], []
    for number, (cell, config) in enumerate(planned, 1):
        log(f"[{number}/{len(planned)}] {cell.name}")
        run_dir = out / "runs" / cell.name
        evaluation = published(cell, config)
        if evaluation is not None:
            log(f"{cell.name}: finished cell recorded in evals/{cell.name}.json, reusing it (no run folder needed)")
            actions[cell.name] = "recorded"
        else:
            actions[cell.name] = _train_or_reuse(cell, config, run_dir, log)
            evaluation = _evaluate_cell(cell, run_dir, out / "evals" / f"{cell.name}.json", episodes, conditions,
                                        log, curves=spec.curves)
        algorithm, task = grids.ALGORITHM_LABELS[cell.algo], grids.TASK_LABELS[cell.task]
        for column in spec.metrics:
            named, metric = grids.METRICS[column]
            metric = grids.metric_of(metric, cell.task)
            for condition in (named,) if named is not None else spec.conditions:
                for seed, value in enumerate(evaluation["evals"][condition]["metrics"][metric]["per_seed"]):
                    if value is None:
                        continue
                    records.append({"algorithm": algorithm, "architecture": cell.variant.label, "task": task,
                                    "condition": grids.CONDITIONS[condition].label, "metric": column, "seed": seed,
                                    "value": value})
        params_rows.append({"algorithm": algorithm, "task": task, "architecture": cell.variant.label,
                            "params": int(evaluation["params"]),
                            "paper": spec.paper_params.get((cell.task, cell.variant.name), "")})
        if (run_dir / "metrics.csv").exists():  # the run folder here wins: this experiment's curve columns
            curves = _curves_of(run_dir / "metrics.csv", spec.curves)
        else:
            curves = evaluation.get("curves") or {}
            if evaluation.get("curves") is None:
                no_curves.append(cell.name)
        curve_rows.setdefault((cell.algo, cell.task), []).extend(_curve_rows(cell, curves))

    # (a) the table, laid out like the paper's
    labels = _labels(spec)
    row_order = list(itertools.product(*(labels[key] for key in spec.rows)))
    column_order = list(itertools.product(*(labels[key] for key in spec.columns)))
    present_rows = {tuple(r[key] for key in spec.rows) for r in records}
    present_columns = {tuple(r[key] for key in spec.columns) for r in records}
    table = stats.build_table(
        records,
        row_keys=spec.rows,
        column_keys=spec.columns,
        row_header=tuple(_KEY_HEADERS[key] for key in spec.rows),
        row_order=[r for r in row_order if r in present_rows],
        column_order=[c for c in column_order if c in present_columns],
    )
    reference = ({key: f"{mean:.2f} ± {std:.2f}" for key, (mean, std) in _paper_cells(spec, table).items()}
                 if spec.paper else None)
    ordering = ordering_notes(spec, table)
    files = []

    # (b) learning curves
    for (algo, task), rows in curve_rows.items():
        present = [c for c in spec.curves if any(r["metric"] == c for r in rows)]
        absent = [c for c in spec.curves if c not in present]
        if absent:
            notes.append(f"{grids.ALGORITHM_LABELS[algo]} {grids.TASK_LABELS[task]}: no "
                         f"{', '.join(absent)} logged by its cells, so no curve for it")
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
    params_csv = "algorithm,task,architecture,params,paper\n" + "".join(
        f"{r['algorithm']},{r['task']},{r['architecture']},{r['params']},{r['paper']}\n" for r in params_rows
    )
    files.append(atomic_write_text(out / f"{spec.name}_params.csv", params_csv))

    if spec.paper:
        theirs = ", ".join(grids.ALGORITHM_LABELS[a] for a in spec.paper_algorithms)
        notes.append(f"The paper's numbers are {theirs}'s; its ± is {spec.paper_spread}, ours the standard deviation "
                     "over our seeds.")
        ours = sorted({cell.algo for cell, _ in planned} - set(spec.paper_algorithms))
        if ours and "algorithm" not in spec.rows + spec.columns:
            notes.append(f"Ours are {', '.join(grids.ALGORITHM_LABELS[a] for a in ours)}'s, not {theirs}'s: compare "
                         "the architectures' order, not the values (docs/robotarium.md).")
    if budget == "smoke":
        notes.append("smoke budget: tiny networks and one or two updates; the numbers only show that the pipeline works")
    if unfinished:
        notes.insert(0, f"partial report (--finished-only): {len(planned)} of {grid_size} cells have finished; not "
                        f"yet finished: {', '.join(unfinished)}")
    reused = [name for name, action in actions.items() if action == "reused"]
    if reused:
        notes.append(f"reused finished runs: {', '.join(reused)}")
    recorded = [name for name, action in actions.items() if action == "recorded"]
    if recorded:
        notes.append(f"reused from their evaluation records (evals/<cell>.json; no run folder here): "
                     f"{', '.join(recorded)}")
    if no_curves:
        notes.append(f"no learning curves for {', '.join(no_curves)}: their records were written before records "
                     "kept curves, and their run folders are not here")
    notes.extend(_revision_notes(out, planned))
    csv_path = atomic_write_text(out / f"{spec.name}.csv", stats.table_to_csv(table, reference=reference))
    md_path = out / f"{spec.name}.md"
    files = [md_path, csv_path] + files
    atomic_write_text(md_path, _markdown_report(spec, budget, planned, table, reference, ordering, params_rows, notes,
                                                files))
    log(f"wrote {md_path}")
    return ReproduceResult(files=[Path(f) for f in files], actions=actions, records=records)
