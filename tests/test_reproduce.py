"""`cashmarl reproduce`: smoke grid end to end (tables, curves, parameter counts), resumable, bad input writes
nothing."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from cashmarl import cli
from cashmarl.experiments import grids, reproduce

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _reproduce(argv):
    return cli.main(["reproduce", *argv])


@pytest.fixture(scope="module")
def one_cell(tmp_path_factory):
    """table1, smoke budget, one cell (QMIX / Firefighting / CASH), started from a run folder that was killed
    before its first checkpoint (only config.yaml exists): the first call resumes it, the second reuses it."""
    from cashmarl.training import rundir

    out = tmp_path_factory.mktemp("repro")
    cell = grids.select_cells(grids.get_experiment("table1"), "smoke", algorithms=["qmix"], variants=["cash"])[0]
    rundir.create(out / "runs" / cell.name, grids.train_config(cell, "smoke"))
    first = reproduce.reproduce("table1", "smoke", out, algorithms=["qmix"], variants=["cash"], log=lambda m: None)
    return out, cell, first


def test_smoke_cell_writes_table_curves_and_parameter_counts(one_cell):
    out, cell, first = one_cell
    assert first.actions == {cell.name: "resumed"}
    for name in ("table1.md", "table1.csv", "table1_params.csv", "table1_params.png",
                 "table1_qmix_firefighting_curves.png"):
        assert (out / name).exists(), name
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == PNG_SIGNATURE
    markdown = (out / "table1.md").read_text()
    assert "| QMIX | CASH |" in markdown and "Firefighting ID success" in markdown
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporaries
    assert "logged by its cells" not in markdown  # every curve, SND's included (run.eval_snd), was logged

    # The table's numbers are the per-seed evaluation results, aggregated (mean, ddof=1 std) — not re-derived.
    evaluation = json.loads((out / "evals" / f"{cell.name}.json").read_text())
    rows = list(csv.DictReader(open(out / "table1.csv")))
    assert len(rows) == 1 and rows[0]["Algorithm"] == "QMIX" and rows[0]["Architecture"] == "CASH"
    for column, (team_set, metric) in (("ID success", ("train", "success")), ("OOD SND", ("test", "snd"))):
        per_seed = evaluation["evals"][team_set]["metrics"][metric]["per_seed"]
        assert len(per_seed) == 2
        assert float(rows[0][f"Firefighting {column} mean"]) == pytest.approx(np.mean(per_seed))
        assert float(rows[0][f"Firefighting {column} std"]) == pytest.approx(np.std(per_seed, ddof=1))
    params = list(csv.DictReader(open(out / "table1_params.csv")))
    assert params[0]["architecture"] == "CASH" and int(params[0]["params"]) == evaluation["params"] > 0
    # The paper's Table 1 numbers sit beside ours (QMIX CASH Firefighting: ID 0.96 ± 0.10, OOD SND 0.28 ± 0.03).
    assert rows[0]["Firefighting ID success paper"] == "0.96 ± 0.10"
    assert rows[0]["Firefighting OOD SND paper"] == "0.28 ± 0.03"
    assert "its ± is the standard deviation over its seeds" in markdown


def test_evaluation_records_name_no_path_of_this_machine(one_cell):
    """The evaluation JSON reads the same after the output folder is moved or committed: the run folder relative to
    it, the built-in team files by their place in the package."""
    out, cell, _ = one_cell
    text = (out / "evals" / f"{cell.name}.json").read_text()
    evaluation = json.loads(text)
    for name, summary in evaluation["evals"].items():
        assert summary["run"] == f"runs/{cell.name}", name
        assert summary["team_source"].startswith("team file 'cashmarl/tasks/data/firefighting_3_"), name
    assert str(out) not in text and str(out.resolve()) not in text


def test_second_call_reuses_the_finished_run(one_cell):
    out, cell, _ = one_cell
    metrics_before = (out / "runs" / cell.name / "metrics.csv").read_bytes()
    eval_before = (out / "evals" / f"{cell.name}.json").stat().st_mtime_ns
    again = reproduce.reproduce("table1", "smoke", out, algorithms=["qmix"], variants=["cash"], log=lambda m: None)
    assert again.actions == {cell.name: "reused"}
    assert (out / "runs" / cell.name / "metrics.csv").read_bytes() == metrics_before
    assert (out / "evals" / f"{cell.name}.json").stat().st_mtime_ns == eval_before  # cached evaluation


def test_cells_trained_by_other_code_are_named_in_the_report(one_cell, tmp_path):
    """Each run records the commit that finished it; a report that reuses a cell another commit trained says so
    (and says nothing while every cell is the reporting code's own)."""
    from cashmarl.io import source_revision

    out, cell, _ = one_cell
    final = json.loads((out / "runs" / cell.name / "final_eval.json").read_text())
    assert final["revision"] == source_revision()
    planned = [(cell, grids.train_config(cell, "smoke"))]
    assert reproduce._revision_notes(out, planned) == []
    copy = tmp_path / "runs" / cell.name
    copy.mkdir(parents=True)
    (copy / "final_eval.json").write_text(json.dumps({**final, "revision": "abc1234"}))
    assert reproduce._revision_notes(tmp_path, planned) == [f"cells trained by abc1234: {cell.name}"]
    (copy / "final_eval.json").write_text(json.dumps({k: v for k, v in final.items() if k != "revision"}))
    assert reproduce._revision_notes(tmp_path, planned) == [
        f"cells trained by an unrecorded commit (before revisions were recorded): {cell.name}"]


def test_a_run_with_an_unreadable_final_eval_is_resumed_not_reused(one_cell, tmp_path):
    """Reuse needs a final evaluation of the whole budget (``engine.finished_eval``): a damaged ``final_eval.json``
    makes the cell resume from its newest checkpoint, which rewrites it."""
    import shutil

    out, cell, _ = one_cell
    copy = tmp_path / "runs" / cell.name
    shutil.copytree(out / "runs" / cell.name, copy)
    (copy / "final_eval.json").write_text("{")
    again = reproduce.reproduce("table1", "smoke", tmp_path, algorithms=["qmix"], variants=["cash"],
                                log=lambda m: None)
    assert again.actions == {cell.name: "resumed"}
    assert json.loads((copy / "final_eval.json").read_text())["env_steps"] == \
        grids.train_config(cell, "smoke").run.total_timesteps


def test_a_partial_run_with_another_checkpoint_cadence_resumes_with_the_budgets(one_cell, tmp_path):
    """A run folder whose config differs only in ``NON_RESULT_FIELDS`` (a cadence changed in the budget since the
    run started) is the same result: it is resumed, not refused, with the budget's values written to config.yaml."""
    import shutil

    from cashmarl.training import config as config_lib, rundir

    out, cell, _ = one_cell
    copy = tmp_path / "runs" / cell.name
    shutil.copytree(out / "runs" / cell.name, copy)
    (copy / "final_eval.json").unlink()
    wanted = grids.train_config(cell, "smoke")
    had = config_lib.apply_overrides(wanted, {"run": {"checkpoint_interval": wanted.run.checkpoint_interval + 7,
                                                      "keep_checkpoints": wanted.run.keep_checkpoints + 1}})
    rundir.write_config(rundir.RunDir(copy), had)
    again = reproduce.reproduce("table1", "smoke", tmp_path, algorithms=["qmix"], variants=["cash"],
                                log=lambda m: None)
    assert again.actions == {cell.name: "resumed"}
    assert config_lib.load_yaml_file(copy / "config.yaml") == wanted
    # a difference that changes the result is still refused, naming the field
    rundir.write_config(rundir.RunDir(copy), config_lib.apply_overrides(wanted, {"algorithm": {"lr": 0.123}}))
    with pytest.raises(ValueError, match="algorithm.lr: 0.123 there"):
        reproduce.reproduce("table1", "smoke", tmp_path, algorithms=["qmix"], variants=["cash"], log=lambda m: None)


def test_finished_only_reports_the_finished_cells_and_names_the_others(one_cell, tmp_path, capsys):
    """``--finished-only`` trains nothing: the report holds the finished cell, names every unfinished one, and
    creates no run folder for them; with no finished cell it is a one-line error that writes nothing."""
    out, cell, _ = one_cell
    before = sorted(p.relative_to(out).as_posix() for p in (out / "runs").iterdir())
    partial = reproduce.reproduce("table1", "smoke", out, algorithms=["qmix"], finished_only=True, log=lambda m: None)
    assert partial.actions == {cell.name: "reused"}
    assert sorted(p.relative_to(out).as_posix() for p in (out / "runs").iterdir()) == before
    others = [c.name for c in grids.select_cells(grids.get_experiment("table1"), "smoke", algorithms=["qmix"])
              if c.name != cell.name]
    assert others  # the smoke grid of QMIX has more cells than the one trained
    report = (out / "table1.md").read_text()
    assert f"1 of {len(others) + 1} cells have finished" in report
    assert all(name in report for name in others)
    assert {r["architecture"] for r in partial.records} == {cell.variant.label}

    empty = tmp_path / "empty"
    assert _reproduce(["table1", "--budget", "smoke", "--out", str(empty), "--algos", "qmix", "--finished-only"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no cell of table1" in err, err
    assert not empty.exists()


def test_a_run_of_another_config_is_refused(one_cell, capsys):
    out, _, _ = one_cell
    before = sorted(p.name for p in out.rglob("*"))
    assert _reproduce(["table1", "--budget", "smoke", "--out", str(out), "--algos", "qmix", "--architectures",
                       "cash", "--seeds", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "different config" in err
    assert "(run.num_seeds: 2 there, 3 now;" in err, err  # it names the field that differs
    assert sorted(p.name for p in out.rglob("*")) == before


def _copy_without_runs(out, destination):
    """What is committed of a report folder: everything but ``runs/`` (run folders and checkpoints)."""
    import shutil

    shutil.copytree(out, destination, ignore=lambda folder, names: ["runs"] if folder == str(out) else [])
    assert not (destination / "runs").exists()
    return destination


def test_a_report_folder_without_its_runs_resumes_from_the_evaluation_records(one_cell, tmp_path):
    """The committed part of a report folder (no ``runs/``) is enough on another machine: a finished cell is reused
    from ``evals/<cell>.json`` (config, revision and curves travel with it), nothing is trained, and the table is
    the same."""
    out, cell, _ = one_cell
    record = json.loads((out / "evals" / f"{cell.name}.json").read_text())
    from cashmarl.io import source_revision
    from cashmarl.training import config as config_lib

    assert record["revision"] == source_revision()
    assert config_lib.from_dict(record["config"]) == grids.train_config(cell, "smoke")
    assert {"train/team_return", "eval_ood/success", "eval_ood/snd"} <= set(record["curves"])
    assert set(record["curves"]["eval_ood/success"]) == {"0", "1"}  # both seeds

    moved = _copy_without_runs(out, tmp_path / "moved")
    again = reproduce.reproduce("table1", "smoke", moved, algorithms=["qmix"], variants=["cash"], log=lambda m: None)
    assert again.actions == {cell.name: "recorded"}
    assert not any((moved / "runs").iterdir())  # nothing trained
    assert (moved / "table1.csv").read_text() == (out / "table1.csv").read_text()
    assert (moved / "table1_qmix_firefighting_curves.png").read_bytes()[:8] == PNG_SIGNATURE
    assert "reused from their evaluation records" in (moved / "table1.md").read_text()
    # the record alone also counts as finished for --finished-only
    partial = reproduce.reproduce("table1", "smoke", moved, algorithms=["qmix"], finished_only=True,
                                  log=lambda m: None)
    assert partial.actions == {cell.name: "recorded"}


def test_a_record_from_before_a_new_config_field_is_still_reused(one_cell, tmp_path):
    """Fields added to the config since a record was written read as their defaults, as for checkpoints."""
    out, cell, _ = one_cell
    moved = _copy_without_runs(out, tmp_path / "moved")
    path = moved / "evals" / f"{cell.name}.json"
    record = json.loads(path.read_text())
    del record["config"]["algorithm"]["double_q"]  # an option whose default is the smoke cell's value
    path.write_text(json.dumps(record))
    again = reproduce.reproduce("table1", "smoke", moved, algorithms=["qmix"], variants=["cash"], finished_only=True,
                                log=lambda m: None)
    assert again.actions == {cell.name: "recorded"}


@pytest.mark.parametrize("damage", ["other-config", "no-config", "unparsable-config", "short-budget",
                                    "fewer-episodes"])
def test_a_record_that_does_not_match_the_cell_is_not_reused(one_cell, tmp_path, damage):
    out, cell, _ = one_cell
    moved = _copy_without_runs(out, tmp_path / "moved")
    path = moved / "evals" / f"{cell.name}.json"
    record = json.loads(path.read_text())
    if damage == "other-config":
        record["config"]["algorithm"]["lr"] *= 2
    elif damage == "no-config":
        del record["config"]
    elif damage == "unparsable-config":
        record["config"]["algorithm"]["no_such_option"] = 1
    elif damage == "short-budget":
        record["env_steps"] -= 1
    else:
        record["episodes"] -= 1
    path.write_text(json.dumps(record))
    with pytest.raises(ValueError, match="no cell of table1"):
        reproduce.reproduce("table1", "smoke", moved, algorithms=["qmix"], variants=["cash"], finished_only=True,
                            log=lambda m: None)


def test_logging_only_fields_do_not_make_another_config(one_cell, tmp_path):
    """A run folder that differs only in what the run logs (run.eval_snd, progress, ...) holds the same result: it
    is not refused, as a run of another config is."""
    import shutil

    out, cell, _ = one_cell
    copy = tmp_path / "copy"
    shutil.copytree(out / "runs", copy / "runs")
    config_path = copy / "runs" / cell.name / "config.yaml"
    text = config_path.read_text()
    assert "eval_snd: true" in text and "tensorboard: false" in text
    config_path.write_text(text.replace("eval_snd: true", "eval_snd: false").replace("tensorboard: false",
                                                                                     "tensorboard: true"))
    reproduce.prepare("table1", "smoke", copy, algorithms=["qmix"], variants=["cash"])  # no error
    config_path.write_text(text.replace("eval_interval: 0", "eval_interval: 100"))
    with pytest.raises(ValueError, match="different config"):
        reproduce.prepare("table1", "smoke", copy, algorithms=["qmix"], variants=["cash"])


def test_an_older_record_is_completed_from_the_run_folder_here(one_cell, tmp_path):
    """A record written before records kept the run's config, revision and curves gets them from the run folder,
    without evaluating again."""
    import shutil

    out, cell, _ = one_cell
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    eval_path = copy / "evals" / f"{cell.name}.json"
    full = json.loads(eval_path.read_text())
    eval_path.write_text(json.dumps({k: v for k, v in full.items() if k not in ("config", "revision", "curves")}))
    again = reproduce.reproduce("table1", "smoke", copy, algorithms=["qmix"], variants=["cash"], log=lambda m: None)
    assert again.actions == {cell.name: "reused"}
    assert json.loads(eval_path.read_text()) == full


def test_a_record_of_another_config_at_the_same_update_is_evaluated_again(one_cell, tmp_path):
    """A cell trained again after its preset changed reaches the same update count as the record of the old run:
    the record names the old config, so the new run is evaluated instead of the record being reused."""
    import shutil

    out, cell, _ = one_cell
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    eval_path = copy / "evals" / f"{cell.name}.json"
    full = json.loads(eval_path.read_text())
    stale = json.loads(json.dumps(full))
    stale["config"]["algorithm"]["lr"] *= 2  # the old run's config
    for summary in stale["evals"].values():
        summary["metrics"]["success"]["per_seed"] = [0.123] * len(summary["metrics"]["success"]["per_seed"])
    eval_path.write_text(json.dumps(stale))
    reproduce.reproduce("table1", "smoke", copy, algorithms=["qmix"], variants=["cash"], log=lambda m: None)
    assert json.loads(eval_path.read_text()) == full  # evaluated again: the run's config and numbers
    assert (copy / "table1.csv").read_text() == (out / "table1.csv").read_text()


def test_curves_are_thinned_to_bin_means():
    points = [[float(10 * i), float(i % 7)] for i in range(450)]
    thinned = reproduce._thin(points)
    assert len(thinned) == reproduce.CURVE_POINTS
    start = 0
    for timestep, value in thinned:  # contiguous bins of 3 or 2 points (450 = 50 x 3 + 150 x 2), in order
        size = 3 if start < 150 else 2
        chunk = points[start:start + size]
        assert timestep == chunk[-1][0] and value == pytest.approx(sum(v for _, v in chunk) / size)
        start += size
    assert start == 450
    assert reproduce._thin(points[:5]) == points[:5]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["table9", "--budget", "smoke"], "unknown experiment 'table9'"),
        (["table1", "--budget", "huge"], "unknown budget 'huge'"),
        (["table1", "--budget", "smoke", "--algos", "sac"], "algorithm 'sac'"),
        (["indv", "--budget", "smoke", "--architectures", "rnn-exp"], "architecture 'rnn-exp'"),
        (["table1", "--budget", "smoke", "--tasks", "volcano"], "task 'volcano'"),
    ],
)
def test_bad_input_gives_one_line_and_writes_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "report"
    assert _reproduce(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("cashmarl: error:") and message in err, err
    assert not out.exists()


def test_missing_parent_directory_is_refused(tmp_path, capsys):
    assert _reproduce(["table1", "--out", str(tmp_path / "a" / "b")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_every_experiment_and_budget_builds_valid_configs():
    # Config validation only (nothing compiles): every cell of every grid under every budget is a valid run.
    for experiment in grids.EXPERIMENTS.values():
        for budget in grids.BUDGETS:
            cells = grids.select_cells(experiment, budget)
            assert cells
            for cell in cells:
                config = grids.train_config(cell, budget)
                assert config.network.architecture == cell.variant.architecture
                assert config.run.eval_snd == any(curve.endswith("/snd") for curve in experiment.curves)
                if experiment.fixed_teams:
                    assert config.task.team_sampling == "fixed-per-seed"
                if cell.variant.name == "cash-no-ln":
                    assert config.network.layer_norm is False
                if experiment.name == "scale":
                    assert (config.task.num_agents, config.task.neighbours) == (12, 3)
    paper = grids.train_config(grids.select_cells(grids.get_experiment("table1"), "paper")[0], "paper")
    assert paper.run.num_seeds == 10 and paper.run.total_timesteps == 5_000_000  # QMIX paper settings


def test_table1_cpu_checkpoints_dagger_every_iteration_and_the_others_every_million_steps():
    # An interrupted Table-1 cpu run resumes close to where it stopped: DAgger's cells (100k env steps, ~45 min each
    # on a slow CPU) would otherwise never reach a 1M-step checkpoint and start over.
    from cashmarl.algorithms import dagger

    table1 = grids.get_experiment("table1")
    for cell in grids.select_cells(table1, "cpu"):
        config = grids.train_config(cell, "cpu")
        if cell.algo == "dagger":
            per_iteration = dagger.steps_per_iteration(config.algorithm)
            assert config.run.checkpoint_interval <= per_iteration < config.run.total_timesteps
        else:
            assert config.run.checkpoint_interval == 1_000_000
    with pytest.raises(ValueError, match="budget 'cpu' overrides algorithm 'mappo', which it does not train"):
        grids.Experiment(name="x", title="x", algorithms=("qmix",), tasks=("firefighting",), variants=("cash",),
                         metrics=table1.metrics, curves=(), smoke_subset={},
                         budgets={"cpu": {"algorithm_overrides": {"mappo": {}}}})


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_full_smoke_budget_of_table1(tmp_path):
    # Every algorithm of Table 1 on the smoke subset (6 runs); minutes on an idle 2-core CPU.
    result = reproduce.reproduce("table1", "smoke", tmp_path, log=lambda m: None)
    assert set(result.actions.values()) == {"trained"}
    rows = list(csv.DictReader(open(tmp_path / "table1.csv")))
    assert {(r["Algorithm"], r["Architecture"]) for r in rows} == {
        (a, v) for a in ("QMIX", "MAPPO", "DAgger") for v in ("RNN-IMP", "CASH")
    }
    for row in rows:
        if row["Architecture"] == "RNN-IMP":
            assert float(row["Firefighting OOD SND mean"]) == 0.0  # capabilities zeroed: SND 0 by construction
