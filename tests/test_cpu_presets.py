"""The cpu presets: what they change from the paper's, and that each one learns (a learning signal, not a score).

Success-rate and timing targets are benchmark figures (benchmarks/seed_robustness.py, docs/learning.md), not tests.
"""

import dataclasses

import jax
import numpy as np
import pytest

from cashmarl.training import config as config_lib
from cashmarl.training import engine
from cashmarl.training.config import build_config

from tiny_tasks import register_rendezvous


@pytest.mark.parametrize("algo", ["qmix", "mappo", "dagger"])
@pytest.mark.parametrize("task", ["firefighting", "mining"])
def test_every_algorithm_and_task_has_a_cpu_preset_and_paper_stays_the_papers(algo, task):
    paper = build_config(algo, task, "cash")
    cpu = build_config(algo, task, "cash", preset_name="cpu")
    assert cpu.run.total_timesteps < paper.run.total_timesteps
    if algo == "mappo":
        assert paper.algorithm.entropy_coef == 0.01 and cpu.algorithm.entropy_coef == 0.03
        assert (paper.algorithm.actor_lr, cpu.algorithm.actor_lr, cpu.algorithm.critic_lr) == (2e-3, 7e-4, 7e-4)
        assert (cpu.network.hidden_dim, cpu.network.hyper_hidden_dim) == (32, 16)  # the paper's widths
        # Firefighting: CASH's critic as wide as the RNNs' (learning.md F4/F5), whose own width stays the actor's
        assert paper.algorithm.critic_hidden_dim == 0
        assert cpu.algorithm.critic_hidden_dim == {"firefighting": 128, "mining": 0}[task]
        rnn = build_config(algo, task, "rnn-exp", preset_name="cpu")
        assert rnn.algorithm.critic_hidden_dim == 0 and rnn.network.hidden_dim == 128
    if algo == "qmix":
        # the budget differs; Firefighting copies its targets 4x as often (learning.md QF1r / QF2)
        target_interval = {"firefighting": 50, "mining": 200}[task]
        assert cpu.algorithm == dataclasses.replace(paper.algorithm, target_update_interval=target_interval)
        assert paper.algorithm.target_update_interval == 200
        assert cpu.run.total_timesteps == 3_000_000  # Mining too: at 1.5M seeds stall on unseen teams (learning.md Q5)
    if algo == "dagger":  # the wider learner; Mining with half the gradient steps (learning.md, D1-D6, DF6-DF11)
        rnn = build_config(algo, task, "rnn-exp", preset_name="cpu").network.hidden_dim
        widths = (cpu.network.hidden_dim, cpu.network.hyper_hidden_dim, rnn, cpu.algorithm.updates_per_iteration)
        assert widths == (128, 64, 256, {"mining": 50, "firefighting": 100}[task])
        # the learner collects every iteration after the expert's initial episodes (learning.md D21, DF16)
        assert (cpu.algorithm.beta, paper.algorithm.beta) == (0.0, 1.0)
        assert paper.algorithm.beta_schedule == cpu.algorithm.beta_schedule == "linear"
        narrow = build_config(algo, "material_transport", "cash", preset_name="cpu")  # the other tasks' default
        assert (narrow.network.hidden_dim, narrow.algorithm.updates_per_iteration) == (32, 100)
        assert paper.network.hidden_dim == 2048 and paper.algorithm.updates_per_iteration == 100
    # Firefighting's cpu presets train on the teams that can cover both fires (learning.md F3, DF2); paper: the pool
    assert paper.task.train_teams == "train"
    assert cpu.task.train_teams == ("train-feasible" if task == "firefighting" else "train")
    fixed = build_config(algo, task, "rnn-id", preset_name="cpu").task  # still one fixed team per seed, from them
    assert fixed.team_sampling == "fixed-per-seed" and fixed.train_teams == cpu.task.train_teams


def test_quickstart_is_the_dagger_cpu_preset_on_mining_and_mappo_on_request():
    from cashmarl.cli import quickstart_config
    from cashmarl.io import source_revision

    config = quickstart_config(progress=False)
    cpu = build_config("dagger", "mining", "cash", preset_name="cpu")
    assert config.algo == "dagger" and config.algorithm == cpu.algorithm and config.network == cpu.network
    assert config.run.total_timesteps == cpu.run.total_timesteps == 100_000
    mappo = quickstart_config(progress=False, algo="mappo")
    cpu = build_config("mappo", "mining", "cash", preset_name="cpu")
    assert mappo.algorithm == cpu.algorithm and mappo.network == cpu.network
    assert mappo.run.total_timesteps == cpu.run.total_timesteps == 1_000_000
    assert mappo.run.eval_interval == 100_000
    assert config.task.test_teams == "test"  # the paper's unseen teams are the quickstart's OOD check
    # the policy is chosen on training and validation teams, never on the test teams it reports
    assert config.task.validation_teams == "validation"
    assert config.run.select_metric == "eval_id/success,eval_val/success"
    assert quickstart_config(timesteps=5000, progress=False, algo="mappo").run.total_timesteps == 5000
    assert source_revision()  # a commit hash or 'unknown (...)', printed with the results


def test_dagger_quickstart_counts_its_budget_in_iterations():
    from cashmarl.cli import quickstart_config

    config = quickstart_config(progress=False, algo="dagger")
    cpu = build_config("dagger", "mining", "cash", preset_name="cpu")
    assert config.algorithm == cpu.algorithm and config.network == cpu.network
    assert config.run.eval_interval == 10_000  # after every iteration: the selection sees each policy
    short = quickstart_config(timesteps=30_000, progress=False, algo="dagger")
    assert (short.algorithm.iterations, short.run.total_timesteps) == (3, 30_000)
    with pytest.raises(ValueError, match="--timesteps 25000: DAgger trains whole iterations of 10,000 env steps"):
        quickstart_config(timesteps=25_000, progress=False, algo="dagger")


@pytest.mark.timeout(600)
def test_mappo_cpu_preset_learns_mining_within_seconds():
    # 80 updates (64k env steps, a few seconds) of the cpu preset's hyperparameters at full width. Random robots
    # score about -15 per episode (-0.1 per robot and step until the quotas are met); within these updates the
    # robots learn to drive into a deposit and load (+2.5 each), which lifts the return to about -11.5 (measured
    # 3.8 above the start on this CPU) before the first deliveries (+10) come later.
    config = build_config("mappo", "mining", "cash", preset_name="cpu", overrides={
        "run": {"total_timesteps": 64_000, "num_seeds": 1, "eval_interval": 0, "progress": False,
                "tensorboard": False, "eval_episodes": 4}})
    algorithm = engine.build_algorithm(config)
    state = algorithm.init(jax.random.PRNGKey(0), seed=0)
    chunk = jax.jit(lambda s: jax.lax.scan(lambda c, _: algorithm.update(c), s, None, length=20))
    state, first = chunk(state)
    for _ in range(3):
        state, last = chunk(state)
    early, late = float(np.mean(first["team_return"][:5])), float(np.mean(last["team_return"][-5:]))
    assert late > early + 2.5, (early, late)


@pytest.mark.timeout(600)
def test_quickstart_command_reports_id_validation_and_test_teams_and_the_kept_policy(tmp_path, capsys):
    import json

    from cashmarl import cli

    # MAPPO for two updates (the command's path is every algorithm's; DAgger's config: the test above).
    assert cli.main(["quickstart", "--algo", "mappo", "--timesteps", "1600", "--run-dir", str(tmp_path / "qs"),
                     "--no-progress"]) == 0
    captured = capsys.readouterr()
    out = captured.out
    assert "quickstart: MAPPO + CASH on mining (preset cpu), 1,600 env steps" in captured.err
    for label in ("training teams (ID)", "validation teams (selection)", "unseen test teams (OOD)"):
        assert label in out and f"{label} before training" in out
    final = json.loads((tmp_path / "qs" / "final_eval.json").read_text())
    assert final["select_metric"] == "eval_id/success,eval_val/success"
    kept = final["selected_env_steps"][0]
    assert kept in (0, 800, 1600) and f"from env step(s) {kept:,}" in out


# Env steps of each learning-signal run on Rendezvous: MAPPO 20 updates (16 envs x 50 steps), QMIX 100 updates (8
# episodes and one gradient step each), DAgger one iteration (200 episodes, 100 gradient steps on 64 episodes).
TINY_TASK_BUDGETS = {"mappo": 16_000, "qmix": 40_000, "dagger": 10_000}
EVAL_KEYS = 4


@pytest.fixture(scope="module")
def rendezvous():
    return register_rendezvous()


@pytest.mark.timeout(300)
@pytest.mark.parametrize("algo", list(TINY_TASK_BUDGETS))
def test_cpu_preset_improves_the_greedy_return_on_a_tiny_task(algo, rendezvous):
    # The cpu preset's algorithm and network sections, on Rendezvous (tests/tiny_tasks.py: a dense reward of minus
    # each robot's distance to the goal, 2 robots, 50 steps). The preset functions know only the built-in tasks'
    # budgets, so they are asked for Mining's preset (whose algorithm and network sections are every built-in
    # task's) and only the run is ours. The network is the preset's own (QMIX: the paper's 64/32; MAPPO and DAgger
    # 32/16), small enough as it is. QMIX keeps the paper's hyperparameters: ε still anneals over 800k transitions,
    # so the replay holds near-random behaviour, which the greedy policy learns from off-policy; nothing is shortened
    # but the budget (over which QMIX and MAPPO decay their learning rates) and DAgger's iterations (its run length).
    # DAgger's Firefighting and Mining presets are wider (128/64) than its other tasks' (32/16); the narrow one
    # (Material Transport's) keeps this test fast.
    cpu = config_lib.algorithm_entry(algo).presets["cpu"]("material_transport" if algo == "dagger" else "mining",
                                                          "cash")
    algorithm_section = dict(cpu.get("algorithm", {}))
    if algo == "dagger":
        algorithm_section["iterations"] = 1
    config = build_config(algo, rendezvous, "cash", overrides={
        "network": cpu["network"], "algorithm": algorithm_section,
        "run": {"total_timesteps": TINY_TASK_BUDGETS[algo], "num_seeds": 1, "eval_interval": 0, "eval_episodes": 128,
                "progress": False, "tensorboard": False}})
    algorithm = engine.build_algorithm(config)
    updates = engine.num_updates_for(config, algorithm)
    # One compiled evaluation of the greedy policy, before and after training, with the same EVAL_KEYS keys (the same
    # goals and teams, so the two differ by the policy only); one compiled program for all updates.
    greedy_returns = jax.jit(jax.vmap(lambda state, key: algorithm.evaluate(state, key)["eval_id/team_return"],
                                      in_axes=(None, 0)))
    train = jax.jit(lambda state: jax.lax.scan(lambda s, _: algorithm.update(s), state, None, length=updates)[0])
    keys = jax.random.split(jax.random.PRNGKey(1), EVAL_KEYS)
    state = algorithm.init(jax.random.PRNGKey(0), seed=0)
    untrained = np.asarray(greedy_returns(state, keys))
    trained = np.asarray(greedy_returns(train(state), keys))
    # Evaluation noise: the spread (max - min) of one policy's return over the EVAL_KEYS evaluations of 128 episodes
    # each; measured 1-9 for untrained policies (a random greedy policy mostly walks one way, so its return depends on
    # the goal) and 0.3-3 after training. The range of 4 draws is about 2 standard deviations of one evaluation, so
    # 3 x the spread is about 6 of them, and about 8 of the difference of the two 4-key means (sd x sqrt(2/4)).
    # Measured here: gains of 44 (MAPPO), 87 (QMIX), 43 (DAgger), 6x, 18x and 6x the spread; over 4 other
    # initialisations 57-125, 16-110 and 69-101, at least 5x. The trained returns (-7 to -24) also beat robots that
    # stand still (about -38). With (near-)zero learning rates the gain is exactly 0 (same parameters and keys).
    noise = max(np.ptp(untrained), np.ptp(trained))
    assert trained.mean() - untrained.mean() > 3 * noise, (untrained, trained)
