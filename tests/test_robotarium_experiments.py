"""The Robotarium experiments: training every algorithm and architecture on Material Transport and Predator Capture
Prey at tiny budgets, the paper presets (EPyMARL QMIX), `cashmarl reproduce robotarium|online-cap|zero-shot-12`
(tables in the paper's layout with its numbers beside ours, curves), and 4-robot policies on 12 robots."""

from __future__ import annotations

import csv
import json

import jax
import numpy as np
import pytest

from cashmarl.experiments import grids, reproduce
from cashmarl.training import config as config_lib

MT, PCP = "material_transport", "predator_capture_prey"
ROBOTARIUM = ("robotarium", "online-cap", "zero-shot-12")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------------------------------------------
# Presets (config only: nothing compiles)


@pytest.mark.parametrize("task,hyper_init_scale", [(MT, 0.5), (PCP, 0.2)])
def test_qmix_paper_preset_is_cash_marblers_epymarl_qmix(task, hyper_init_scale):
    config = config_lib.build_config("qmix", task, "cash")
    algo = config.algorithm
    # CASH-MARBLER's saved configs, where the paper's EPyMARL table differs (docs/robotarium.md, "Training").
    assert (algo.lr, algo.lr_linear_decay, algo.gamma, algo.target_update_tau) == (1e-4, False, 0.99, 0.01)
    assert (algo.td_lambda, algo.max_grad_norm, algo.epsilon_anneal_transitions) == (0.0, 10.0, 50_000)
    assert (algo.buffer_size, algo.batch_size, algo.mixer_embed_dim, algo.mixer_hypernet_hidden) == (5000, 32, 32, 64)
    assert algo.gradient_steps == algo.num_envs  # one gradient step per collected episode
    assert config.run.total_timesteps == 5_050_000
    assert (config.network.hidden_dim, config.network.hyper_hidden_dim) == (128, 64)
    assert config.network.hyper_init_scale == hyper_init_scale
    assert config_lib.build_config("qmix", task, "rnn-exp").network.hidden_dim == 256
    # The JaxMARL tasks keep the JaxMARL QMIX.
    mining = config_lib.build_config("qmix", "mining", "cash")
    assert (mining.algorithm.lr, mining.algorithm.target_update_tau, mining.algorithm.gradient_steps) == (0.005, 0, 1)


@pytest.mark.parametrize("task,episode", [(MT, 70), (PCP, 80)])
def test_mappo_and_dagger_presets_use_the_tasks_episode_length(task, episode):
    from cashmarl.algorithms import dagger

    for preset in ("paper", "cpu"):
        mappo = config_lib.build_config("mappo", task, "cash", preset_name=preset)
        assert mappo.algorithm.rollout_length == episode  # whole episodes, as NUM_STEPS 50 on the 50-step tasks
        imitation = config_lib.build_config("dagger", task, "cash", preset_name=preset)
        per_iteration = dagger.steps_per_iteration(imitation.algorithm, episode)
        assert imitation.run.total_timesteps == imitation.algorithm.iterations * per_iteration
    assert config_lib.build_config("mappo", "mining", "cash").algorithm.rollout_length == 50


@pytest.mark.parametrize("algo", ["qmix", "mappo", "dagger"])
@pytest.mark.parametrize("task", [MT, PCP])
def test_every_architecture_has_paper_and_cpu_presets(algo, task):
    for architecture in ("cash", "rnn-exp", "rnn-imp", "rnn-id", "indv"):
        paper = config_lib.build_config(algo, task, architecture)
        cpu = config_lib.build_config(algo, task, architecture, preset_name="cpu")
        assert cpu.run.total_timesteps < paper.run.total_timesteps
        if architecture in ("rnn-id", "indv"):
            assert paper.task.team_sampling == cpu.task.team_sampling == "fixed-per-seed"


def test_the_three_experiments_train_the_same_runs():
    # One --out folder serves all three tables: their cells' configs are identical under every budget.
    for budget in grids.BUDGETS:
        configs = {name: [grids.train_config(cell, budget) for cell in
                          grids.select_cells(grids.get_experiment(name), budget)] for name in ROBOTARIUM}
        assert configs["robotarium"] == configs["online-cap"] == configs["zero-shot-12"]
        for config in configs["robotarium"]:
            assert config.task.num_agents is None and config.task.neighbours == 3  # 4 robots, 3 nearest observed
    paper = grids.train_config(grids.select_cells(grids.get_experiment("robotarium"), "paper")[0], "paper")
    assert paper.run.num_seeds == 3 and grids.eval_episodes("paper", grids.get_experiment("robotarium")) == 500
    assert grids.experiment_conditions(grids.get_experiment("online-cap")) == ("battery_drain", "failure")


def test_each_budget_trains_one_algorithm_by_default_and_others_on_request():
    spec = grids.get_experiment("robotarium")
    # The paper's QMIX for smoke and paper; DAgger for cpu, where QMIX does not learn these tasks in CPU minutes.
    assert {c.algo for c in grids.select_cells(spec, "paper")} == {c.algo for c in grids.select_cells(spec, "smoke")} \
        == {"qmix"}
    assert {c.algo for c in grids.select_cells(spec, "cpu")} == {"dagger"}
    assert {c.algo for c in grids.select_cells(spec, "cpu", algorithms=["qmix"])} == {"qmix"}
    # The table has no algorithm rows, so two algorithms in one report are refused before anything runs.
    with pytest.raises(ValueError, match="tables one algorithm at a time; choose one of qmix, dagger with --algos"):
        grids.select_cells(spec, "cpu", algorithms=["qmix", "dagger"])
    # Table 1 has algorithm rows: all three at once.
    assert {c.algo for c in grids.select_cells(grids.get_experiment("table1"), "cpu")} == {"qmix", "mappo", "dagger"}


def test_an_experiment_without_algorithm_rows_must_default_to_one_algorithm_per_budget():
    with pytest.raises(ValueError, match="'algorithm' has several values"):
        grids.Experiment(name="x", title="x", algorithms=("qmix", "dagger"), tasks=(MT,), variants=("cash",),
                         metrics=("Reward",), curves=(), smoke_subset={}, conditions=("train",),
                         rows=("architecture",), columns=("metric",), budgets={"cpu": {"algorithms": ("dagger",)}})
    grids.Experiment(name="x", title="x", algorithms=("qmix", "dagger"), tasks=(MT,), variants=("cash",),
                     metrics=("Reward",), curves=(), smoke_subset={"algorithms": ("qmix",)}, conditions=("train",),
                     rows=("architecture",), columns=("metric",),
                     budgets={"cpu": {"algorithms": ("dagger",)}, "paper": {"algorithms": ("qmix",)}})


def test_task_completion_is_each_tasks_own_metric():
    assert grids.metric_of(grids.COMPLETION, MT) == "material_delivered"
    assert grids.metric_of(grids.COMPLETION, PCP) == "prey_captured"
    assert grids.metric_of("makespan", MT) == "makespan"
    with pytest.raises(ValueError, match="'mining' declares no completion_metric"):
        grids.metric_of(grids.COMPLETION, "mining")


def test_conditions_evaluate_under_the_papers_change():
    from cashmarl.tasks.capability_changes import paper_change
    from cashmarl.tasks.registry import make

    assert grids.CONDITIONS["train"].capability_change is None
    assert grids.CONDITIONS["zero-shot-12"].capability_change is None
    env = make(PCP)
    # evaluate_trained(capability_change=condition.capability_change) applies paper_change(env, kind)
    failure = paper_change(env, grids.CONDITIONS["failure"].capability_change)
    drain = paper_change(env, grids.CONDITIONS["battery_drain"].capability_change)
    assert (failure.kind, failure.factor) == ("failure", 0.25)
    assert (drain.kind, drain.factor) == ("battery_drain", 0.999)
    assert drain.capabilities == ("sensing_radius", "capture_radius")


def test_an_experiment_whose_layout_leaves_out_a_varying_key_is_refused():
    with pytest.raises(ValueError, match="'task' has several values"):
        grids.Experiment(name="x", title="x", algorithms=("qmix",), tasks=(MT, PCP), variants=("cash",),
                         metrics=("Reward",), curves=(), smoke_subset={}, conditions=("train",),
                         rows=("architecture",), columns=("metric",))
    with pytest.raises(ValueError, match="conditions are needed"):
        grids.Experiment(name="x", title="x", algorithms=("qmix",), tasks=(MT,), variants=("cash",),
                         metrics=("Reward",), curves=(), smoke_subset={})


# ---------------------------------------------------------------------------------------------------------------
# The report, from stand-in evaluations (no training): layout, the paper's numbers beside ours, the ordering in words

# Per-seed values a stand-in evaluation returns: CASH best, RNN-EXP second, RNN-IMP last in every column.
_FAKE = {"cash": 3.0, "rnn-exp": 2.0, "rnn-imp": 1.0}


def _fake_evaluation(cell, run_dir, eval_path, episodes, conditions, log, curves=()):
    level = _FAKE[cell.variant.name]
    metrics = {"team_return": 10 * level, "makespan": 80 - level, "collision": 0.1 * (4 - level),
               "material_delivered": 0.2 * level, "prey_captured": 0.25 * level, "success": 0.0, "snd": 0.0}
    summary = {"metrics": {name: {"per_seed": [value, value + 0.1, value - 0.1]} for name, value in metrics.items()}}
    return {"params": 1000 * int(level), "update": 1, "evals": {name: summary for name in conditions}}


@pytest.fixture
def fake_training(monkeypatch):
    monkeypatch.setattr(reproduce, "_train_or_reuse", lambda cell, config, run_dir, log: "trained")
    monkeypatch.setattr(reproduce, "_evaluate_cell", _fake_evaluation)


def test_robotarium_table_has_the_papers_layout_and_numbers(fake_training, tmp_path):
    result = reproduce.reproduce("robotarium", "cpu", tmp_path, log=lambda m: None)
    assert len(result.actions) == 6
    rows = list(csv.DictReader(open(tmp_path / "robotarium.csv")))
    # Rows task x architecture (the paper's order), columns the metrics, each with the paper's number beside it.
    assert [(r["Task"], r["Architecture"]) for r in rows] == [
        (task, arch) for task in ("Material Transport", "Predator Capture Prey")
        for arch in ("RNN-IMP", "RNN-EXP", "CASH")]
    mt_cash = rows[2]
    assert float(mt_cash["Reward mean"]) == pytest.approx(30.0) and float(mt_cash["Reward std"]) == pytest.approx(0.1)
    assert mt_cash["Reward paper"] == "14.84 ± 7.91" and mt_cash["Makespan paper"] == "49.79 ± 12.87"
    assert rows[3]["Collisions paper"] == "0.03 ± 0.18"  # PCP RNN-IMP
    markdown = (tmp_path / "robotarium.md").read_text()
    assert "| Task | Architecture | Reward | Reward (paper) |" in markdown
    params = list(csv.DictReader(open(tmp_path / "robotarium_params.csv")))
    assert {(p["task"], p["architecture"]): p["paper"] for p in params}[("Predator Capture Prey", "CASH")] == "164K"
    # In words: the paper has CASH > RNN-EXP > RNN-IMP on MT reward, and so do the stand-ins; on PCP reward the paper
    # has RNN-IMP above RNN-EXP, the stand-ins not: 2 of 3 pairs hold, CASH best in both.
    assert ("Material Transport / Reward (↑): paper CASH > RNN-EXP > RNN-IMP; ours CASH > RNN-EXP > RNN-IMP — the "
            "paper's ordering holds; the paper's best (CASH) is ours too.") in markdown
    assert ("Predator Capture Prey / Reward (↑): paper CASH > RNN-IMP > RNN-EXP; ours CASH > RNN-EXP > RNN-IMP "
            "— the paper's ordering holds for 2 of 3 pairs") in markdown
    # Makespan: lower is better; the paper's ties (PCP collisions 0.03 = 0.03) are not counted as orderings.
    assert "Material Transport / Makespan (↓): paper CASH > RNN-EXP > RNN-IMP" in markdown
    assert "Predator Capture Prey / Collisions (↓): paper CASH > RNN-EXP = RNN-IMP" in markdown
    for name in ("robotarium.md", "robotarium.csv", "robotarium_params.png", "robotarium_params.csv"):
        assert (tmp_path / name).exists()
    # Which algorithm trained, and that the paper's numbers beside ours are another algorithm's; the commit.
    assert "Trained with DAgger; report written by cashmarl " in markdown
    assert "Ours are DAgger's, not QMIX's" in markdown
    assert {p["algorithm"] for p in params} == {"DAgger"}


def test_online_cap_and_zero_shot_tables_group_rows_by_condition(fake_training, tmp_path):
    reproduce.reproduce("online-cap", "cpu", tmp_path, log=lambda m: None)
    rows = list(csv.DictReader(open(tmp_path / "online-cap.csv")))
    assert [(r["Condition"], r["Architecture"]) for r in rows] == [
        (change, arch) for change in ("Battery Drain", "Failure") for arch in ("RNN-IMP", "RNN-EXP", "CASH")]
    assert rows[0]["Material Transport Reward paper"] == "-0.39 ± 11.98"
    assert rows[5]["Predator Capture Prey Makespan paper"] == "78.95 ± 7.66"  # Failure, CASH

    reproduce.reproduce("zero-shot-12", "cpu", tmp_path, log=lambda m: None)
    rows = list(csv.DictReader(open(tmp_path / "zero-shot-12.csv")))
    assert [r["Condition"] for r in rows] == ["Zero-Shot (4 → 12)"] * 3
    # Task completion is material delivered (MT) and prey captured (PCP): the stand-ins' 0.2 / 0.25 per level.
    cash = rows[2]
    assert float(cash["Material Transport Task completion mean"]) == pytest.approx(0.6)
    assert float(cash["Predator Capture Prey Task completion mean"]) == pytest.approx(0.75)
    assert cash["Material Transport Task completion paper"] == "0.67 ± 0.40"


# ---------------------------------------------------------------------------------------------------------------
# Tiny-budget training of every architecture on both tasks (real training; compile-bound, hence slow)

_TINY = {
    "qmix": {"algorithm": {"num_envs": 2, "buffer_size": 8, "batch_size": 2, "gradient_steps": 1}},
    "mappo": {"algorithm": {"num_envs": 2, "update_epochs": 1, "num_minibatches": 1}},
    "dagger": {"algorithm": {"iterations": 1, "num_envs": 2, "initial_trajectories": 2, "trajectories_per_iteration": 2,
                             "buffer_size": 8, "updates_per_iteration": 1, "batch_size": 2}},
}
_EVERY = [("qmix", arch) for arch in ("cash", "rnn-exp", "rnn-imp", "rnn-id", "indv")]
_EVERY += [("mappo", "cash"), ("mappo", "indv"), ("dagger", "cash"), ("dagger", "rnn-id")]


@pytest.mark.slow
@pytest.mark.timeout(1800)
@pytest.mark.parametrize("task", [MT, PCP])
@pytest.mark.parametrize("algo,architecture", _EVERY)
def test_tiny_training_of_every_architecture(tmp_path, algo, architecture, task):
    from cashmarl.evaluation import evaluate as evaluate_lib
    from cashmarl.tasks.registry import task_entry
    from cashmarl.training import engine

    episode = task_entry(task).max_steps
    overrides = config_lib.deep_merge(_TINY[algo], {
        "network": {"hidden_dim": 8, "hyper_hidden_dim": 4},
        "run": {"total_timesteps": 2 * 2 * episode if algo != "dagger" else 2 * episode, "num_seeds": 1,
                "eval_interval": 0, "eval_episodes": 2, "checkpoint_interval": 0, "progress": False,
                "tensorboard": False},
    })
    config = config_lib.build_config(algo, task, architecture, overrides=overrides)
    result = engine.train_from_config(config, run_dir=tmp_path / "run", log=lambda m: None)
    assert result.final_eval["env_steps"] == config.run.total_timesteps
    trained = evaluate_lib.load_run(tmp_path / "run")
    assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree.leaves(trained.params))
    metrics = evaluate_lib.evaluate_trained(trained, "train", episodes=2).per_seed
    completion = task_entry(task).completion_metric
    for name in ("team_return", "makespan", "collision", completion):
        assert np.all(np.isfinite(metrics[name])), name
    assert np.all((1 <= metrics["makespan"]) & (metrics["makespan"] <= episode))
    assert np.all((0 <= metrics[completion]) & (metrics[completion] <= 1))


# ---------------------------------------------------------------------------------------------------------------
# The smoke grids end to end, into one folder: `robotarium` trains, the other two reuse its runs


@pytest.fixture(scope="module")
def smoke_grids(tmp_path_factory):
    out = tmp_path_factory.mktemp("robotarium-smoke")
    results = {name: reproduce.reproduce(name, "smoke", out, log=lambda m: None) for name in ROBOTARIUM}
    return out, results


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_smoke_grids_write_tables_and_plots_and_share_runs(smoke_grids):
    out, results = smoke_grids
    assert set(results["robotarium"].actions.values()) == {"trained"}
    assert set(results["online-cap"].actions.values()) == set(results["zero-shot-12"].actions.values()) == {"reused"}
    for name in ROBOTARIUM:
        for suffix in (".md", ".csv", "_params.csv", "_params.png", f"_qmix_{MT}_curves.png",
                       f"_qmix_{PCP}_curves.png"):
            assert (out / f"{name}{suffix}").exists(), name + suffix
        for png in out.glob(f"{name}*.png"):
            assert png.read_bytes()[:8] == PNG_SIGNATURE
        assert "(paper)" in (out / f"{name}.md").read_text()
    # The table's numbers are the cells' evaluations under each condition, aggregated over seeds.
    evaluation = json.loads((out / "evals" / f"qmix-{MT}-cash.json").read_text())
    assert set(evaluation["evals"]) == {"train", "battery_drain", "failure", "zero-shot-12"}
    rows = {(r["Condition"], r["Architecture"]): r for r in csv.DictReader(open(out / "online-cap.csv"))}
    per_seed = evaluation["evals"]["failure"]["metrics"]["makespan"]["per_seed"]
    assert float(rows[("Failure", "CASH")]["Material Transport Makespan mean"]) == pytest.approx(np.mean(per_seed))


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_zero_shot_12_robot_evaluation_of_a_4_robot_policy_reports_completion(smoke_grids):
    out, _ = smoke_grids
    for task, completion in ((MT, "material_delivered"), (PCP, "prey_captured")):
        evaluation = json.loads((out / "evals" / f"qmix-{task}-cash.json").read_text())
        twelve = evaluation["evals"]["zero-shot-12"]
        assert (twelve["team_size"], twelve["trained_team_size"]) == (12, 4)
        values = np.asarray(twelve["metrics"][completion]["per_seed"])
        assert values.shape == (2,) and np.all((0 <= values) & (values <= 1))
        assert evaluation["evals"]["train"]["team_size"] == 4
    rows = list(csv.DictReader(open(out / "zero-shot-12.csv")))
    assert [r["Architecture"] for r in rows] == ["CASH"]
    assert 0 <= float(rows[0]["Material Transport Task completion mean"]) <= 1
