"""`cashmarl eval` and `cashmarl.load_policy` on a tiny run saved by the engine; bad input writes nothing."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

from cashmarl import cli
from cashmarl.evaluation import evaluate
from cashmarl.training import config as config_lib
from cashmarl.training import engine, rollout

TINY = {
    "network": {"hidden_dim": 8, "hyper_hidden_dim": 4},
    "algorithm": {"num_envs": 4, "buffer_size": 16, "batch_size": 4},
    "run": {"total_timesteps": 400, "num_seeds": 2, "eval_interval": 0, "eval_episodes": 4, "progress": False,
            "tensorboard": False, "checkpoint_interval": 0},
}
EPISODES = 4


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs") / "qmix-tiny"
    config = config_lib.build_config("qmix", "firefighting", "cash", overrides=TINY)
    result = engine.train_from_config(config, run_dir=root)
    return root, result


@pytest.fixture(scope="module")
def trained(saved_run):
    return evaluate.load_run(saved_run[0])


@pytest.fixture(scope="module")
def test_eval(trained):
    # The default (module-level) cache of compiled evaluators: later tests with the same run and episode count reuse it.
    return evaluate.evaluate_trained(trained, "test", episodes=EPISODES, seed=5)


@pytest.fixture(scope="module")
def failure_eval(trained):
    # The paper's Failure on the same run, teams and seed as test_eval (the CLI test below reuses its program).
    return evaluate.evaluate_trained(trained, "test", episodes=EPISODES, seed=5, capability_change="failure")


def _eval(argv):
    return cli.main(["eval", *argv])


def test_loaded_parameters_are_the_trained_ones(saved_run, trained):
    _, result = saved_run
    params_of, _ = trained.algorithm.policy()
    final = jax.vmap(params_of)(result.states[0])  # one program group holds both seeds
    assert trained.num_seeds == 2 and trained.update == result.updates_done
    for got, want in zip(jax.tree.leaves(trained.params), jax.tree.leaves(final)):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    # The two seeds were trained from different keys: their parameters differ.
    leaf = jax.tree.leaves(trained.params)[0]
    assert not np.array_equal(np.asarray(leaf[0]), np.asarray(leaf[1]))


def test_eval_numbers_equal_the_shared_rollout_per_seed(trained, test_eval):
    result = test_eval
    teamset = evaluate.resolve_eval_teams(trained.config, "test")
    # The paper's 10 test teams, cycled: episode e plays team e mod 10.
    teams = jnp.asarray(np.asarray(teamset.teams)[np.arange(EPISODES) % 10], jnp.float32)
    import cashmarl

    env = cashmarl.make("firefighting", teams=teamset)
    policy = rollout.greedy_policy(trained.network)
    for seed in range(2):
        key = jax.random.fold_in(jax.random.PRNGKey(5), seed)
        expected = rollout.evaluate(env, policy, trained.seed_params(seed), key, teams=teams, episodes=EPISODES)
        for name in ("team_return", "success", "fires_extinguished"):
            assert result.per_seed[name][seed] == pytest.approx(float(expected[name]), rel=1e-5, abs=1e-5)
    assert np.all((0.0 <= result.per_seed["snd"]) & (result.per_seed["snd"] <= 1.0))
    assert result.snd_matrix.shape == (2, 3, 3)
    np.testing.assert_allclose(result.snd_matrix, np.swapaxes(result.snd_matrix, 1, 2))
    # Per-team breakdown: episodes add up, and the seed-mean return is their episode-weighted mean.
    assert sum(t["episodes_per_seed"] for t in result.per_team) == EPISODES
    weighted = sum(t["team_return"] * t["episodes_per_seed"] for t in result.per_team) / EPISODES
    assert weighted == pytest.approx(float(np.mean(result.per_seed["team_return"])), rel=1e-6)


def _changed_env(kind):
    import cashmarl
    from cashmarl.tasks.capability_changes import WithCapabilityChange, paper_change

    env = cashmarl.make("firefighting", teams="test")
    return WithCapabilityChange(env, paper_change(env, kind))


def _test_teams(trained):
    teamset = evaluate.resolve_eval_teams(trained.config, "test")
    return jnp.asarray(np.asarray(teamset.teams)[np.arange(EPISODES) % 10], jnp.float32)


def test_failure_eval_plays_the_changed_env(trained, test_eval, failure_eval):
    env = _changed_env("failure")
    assert failure_eval.info["capability_change"] == {
        "kind": "failure", "capabilities": ["water_capacity", "acceleration"], "factor": 0.25, "at_step": 25}
    assert test_eval.info["capability_change"] is None
    policy = rollout.greedy_policy(trained.network)
    teams = _test_teams(trained)
    for seed in range(2):
        key = jax.random.fold_in(jax.random.PRNGKey(5), seed)
        expected = rollout.evaluate(env, policy, trained.seed_params(seed), key, teams=teams, episodes=EPISODES)
        for name in ("team_return", "success", "fires_extinguished"):
            assert failure_eval.per_seed[name][seed] == pytest.approx(float(expected[name]), rel=1e-5, abs=1e-5)
    # The failure changed what happened: the same policies, teams and keys return differently without it.
    assert not np.allclose(failure_eval.per_seed["team_return"], test_eval.per_seed["team_return"])
    # What the robots acted on (action t sees the state after t steps): the test team for the first 25 actions;
    # the failure follows step 25, so from the 26th action on one robot per episode has both capabilities x0.25.
    played = rollout.rollout_episodes(env, policy, trained.seed_params(0), jax.random.PRNGKey(0), EPISODES,
                                      teams=teams)
    seen = np.asarray(played.inputs.capabilities)  # [T, E, N, m]
    np.testing.assert_array_equal(seen[:25], np.broadcast_to(np.asarray(teams), seen[:25].shape))
    for episode in range(EPISODES):
        ratio = seen[25:, episode] / np.asarray(teams)[episode]
        hit = np.flatnonzero(np.any(ratio != 1.0, axis=-1).all(axis=0))
        assert len(hit) == 1, ratio[0]
        np.testing.assert_allclose(ratio[:, hit[0]], 0.25, rtol=1e-6)
        np.testing.assert_array_equal(np.delete(ratio, hit[0], axis=1), 1.0)


def test_train_and_test_share_one_compiled_evaluator(trained, test_eval):
    before = dict(evaluate._EVALUATORS)
    train = evaluate.evaluate_trained(trained, "train", episodes=EPISODES)
    assert evaluate._EVALUATORS == before  # same config and team size: no new program
    assert train.info["teams"] == "train" and train.info["num_teams"] is None  # the Firefighting pool
    assert train.per_team == []


def test_eval_command_prints_a_table_and_writes_json(saved_run, tmp_path, capsys):
    out = tmp_path / "result.json"
    assert _eval([str(saved_run[0]), "--teams", "test", "--episodes", str(EPISODES), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    for name in ("team_return", "success", "fires_extinguished", "snd"):
        assert name in printed
    data = json.loads(out.read_text())
    assert data["algo"] == "qmix" and data["architecture"] == "cash" and data["episodes"] == EPISODES
    for name in ("team_return", "success", "fires_extinguished", "snd"):
        entry = data["metrics"][name]
        assert len(entry["per_seed"]) == 2
        assert entry["mean"] == pytest.approx(np.mean(entry["per_seed"]))
        assert entry["std"] == pytest.approx(np.std(entry["per_seed"], ddof=1))
        assert entry["ci_low"] <= entry["mean"] <= entry["ci_high"]


def test_eval_command_with_battery_drain(saved_run, trained, test_eval, failure_eval, tmp_path, capsys):
    out = tmp_path / "drain.json"
    argv = [str(saved_run[0]), "--teams", "test", "--episodes", str(EPISODES), "--seed", "5"]
    assert _eval(argv + ["--capability-change", "battery-drain", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "capability change: battery drain — every robot's water_capacity, acceleration x0.99" in printed
    data = json.loads(out.read_text())
    assert data["capability_change"] == {"kind": "battery_drain", "capabilities": ["water_capacity", "acceleration"],
                                         "factor": 0.99, "at_step": None}
    drained = np.asarray(data["metrics"]["team_return"]["per_seed"])
    policy = rollout.greedy_policy(trained.network)
    expected = rollout.evaluate(_changed_env("battery_drain"), policy, trained.seed_params(1),
                                jax.random.fold_in(jax.random.PRNGKey(5), 1), teams=_test_teams(trained),
                                episodes=EPISODES)
    assert drained[1] == pytest.approx(float(expected["team_return"]), rel=1e-5, abs=1e-5)
    assert not np.allclose(drained, test_eval.per_seed["team_return"])
    assert not np.allclose(drained, failure_eval.per_seed["team_return"])
    # --capability-change failure on the command line is the Python API's failure evaluation (its program reused).
    before = dict(evaluate._EVALUATORS)
    assert _eval(argv + ["--capability-change", "failure", "--json", str(out)]) == 0
    assert "after step 25" in capsys.readouterr().out
    assert evaluate._EVALUATORS == before
    assert json.loads(out.read_text())["metrics"]["team_return"]["per_seed"] == pytest.approx(
        list(failure_eval.per_seed["team_return"]), rel=1e-6)


def _team_file(path, teams, task="firefighting"):
    path.write_text(yaml.safe_dump({"task": task, "capabilities": ["water_capacity", "acceleration"],
                                    "teams": teams}))
    return path


def test_user_team_file_of_the_trained_size(saved_run, tmp_path, capsys):
    teams = _team_file(tmp_path / "mine.yaml", [[[0.3, 1.0], [0.2, 2.0], [0.1, 3.0]]])
    out = tmp_path / "mine.json"
    assert _eval([str(saved_run[0]), "--teams", str(teams), "--episodes", str(EPISODES), "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["num_teams"] == 1 and data["per_team"][0]["robots"] == [[0.3, 1.0], [0.2, 2.0], [0.1, 3.0]]


def test_every_member_order_plays_each_team_in_each_order_once(saved_run, tmp_path, capsys):
    # Firefighting's 10 test teams of 3 robots: 60 (team, order) rows; 60 episodes play each once, and the numbers
    # are those of the same rows written as a team file.
    listed = evaluate.resolve_eval_teams(config_lib.build_config("qmix", "firefighting", "cash"), "test")
    every = listed.every_order()
    out, same = tmp_path / "every.json", tmp_path / "same.json"
    argv = [str(saved_run[0]), "--episodes", str(every.num_teams)]
    assert _eval(argv + ["--member-orders", "all", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    # a named choice says which file it is (a run may point task.test_teams elsewhere)
    assert ("teams: test, team file 'cashmarl/tasks/data/firefighting_3_test.yaml' (60 teams: every member order of "
            "10 teams of 3 robots, trained on 3)") in printed
    rows = _team_file(tmp_path / "rows.yaml", every.teams.tolist())
    assert _eval(argv + ["--teams", str(rows), "--json", str(same)]) == 0
    data, want = json.loads(out.read_text()), json.loads(same.read_text())
    assert data["num_teams"] == 60 and data["member_orders"] == "all"
    assert [t["episodes_per_seed"] for t in data["per_team"]] == [1] * 60
    assert [t["robots"] for t in data["per_team"][:10]] == np.round(listed.teams, 6).tolist()
    for name in ("success", "team_return"):
        assert data["metrics"][name]["per_seed"] == want["metrics"][name]["per_seed"]
    with pytest.raises(ValueError, match=r"^member_orders='some' is not allowed; choose listed or all$"):
        evaluate.evaluate_run(saved_run[0], "test", episodes=2, member_orders="some")


def test_every_member_order_of_each_seeds_own_team_is_refused_with_one_line(tmp_path, monkeypatch):
    root = tmp_path / "indv-tiny"
    engine.train_from_config(config_lib.build_config("qmix", "firefighting", "indv", overrides=TINY), run_dir=root)
    message = (r"^member_orders='all' needs a team table or pool; this run's 'train' teams are one fixed team per "
               r"seed \(evaluate them in every order with a team file\)$")
    trained = evaluate.load_run(root)
    with pytest.raises(ValueError, match=message):
        evaluate.evaluate_trained(trained, "train", episodes=2, member_orders="all")

    def no_loading(*args, **kwargs):
        raise AssertionError("the checkpoint was loaded before the member orders were checked")

    monkeypatch.setattr(evaluate, "load_run", no_loading)
    with pytest.raises(ValueError, match=message):  # from the run's config alone, before the checkpoint loads
        evaluate.evaluate_run(root, "train", episodes=2, member_orders="all")


@pytest.mark.parametrize(
    "make_argv, message",
    [
        (lambda run, d: [str(d / "nothing-here")], "does not exist"),
        (lambda run, d: [str(d)], "not a run folder"),
        (lambda run, d: [run, "--teams", str(d / "absent.yaml")], "absent.yaml"),
        (lambda run, d: [run, "--teams", "bogus"], "bogus"),
        (lambda run, d: [run, "--teams", str(_team_file(d / "bad.yaml", [[[0.3, 1.0], [0.2]]]))], "bad.yaml"),
        # 4 robots: this run observes all N-1 teammates, so its inputs depend on N.
        (lambda run, d: [run, "--teams", str(_team_file(d / "four.yaml", [[[0.3, 1.0]] * 4]))], "task.neighbours"),
        (lambda run, d: [run, "--json", str(d / "missing" / "x.json")], "does not exist"),
        (lambda run, d: [run, "--capability-change", "battery_drain"],
         "'battery_drain' is not allowed; choose failure or battery-drain"),
        (lambda run, d: [run, "--member-orders", "some"], "'some'"),
    ],
)
def test_bad_input_gives_one_line_and_writes_nothing(saved_run, tmp_path, capsys, make_argv, message):
    before = sorted(p.name for p in tmp_path.iterdir())
    out = tmp_path / "never.json"
    argv = make_argv(str(saved_run[0]), tmp_path)
    if "--json" not in argv:
        argv += ["--json", str(out)]
    assert _eval(argv + ["--episodes", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("cashmarl: error:") and message in err, err
    assert not out.exists()
    created = sorted(p.name for p in tmp_path.iterdir())
    assert set(created) - set(before) <= {"bad.yaml", "four.yaml"}  # only the inputs this test wrote


def test_load_policy_acts_inside_lax_scan(saved_run):
    policy = evaluate.load_policy(saved_run[0], seed=1, teams="test")
    env = policy.env

    @jax.jit
    def episode(key):
        _, state = env.reset(key)

        def step(loop, step_key):
            state, carry = loop
            key_act, key_env = jax.random.split(step_key)
            actions, carry = policy.act(key_act, state, carry)
            _, state, rewards, _, info = env.step(key_env, state, actions)
            return (state, carry), (jnp.stack([actions[a] for a in env.agents]), info["success"])

        _, out = jax.lax.scan(step, (state, policy.initial_carry()), jax.random.split(key, env.max_steps))
        return out

    actions, success = episode(jax.random.PRNGKey(0))
    assert actions.shape == (env.max_steps, 3) and actions.dtype == jnp.int32
    assert np.all((np.asarray(actions) >= 0) & (np.asarray(actions) < env.num_actions))
    # Seed 1's greedy actions: argmax of its network's outputs.
    _, state = env.reset(jax.random.PRNGKey(1))
    carry = policy.initial_carry()
    acted, _ = policy.act(None, state, carry)
    _, q = policy.network.step(policy.params, carry, env.policy_inputs(state), jnp.asarray(False))
    assert [int(acted[a]) for a in env.agents] == list(np.argmax(np.asarray(q), axis=-1))
    with pytest.raises(ValueError, match="seed=7"):
        evaluate.load_policy(saved_run[0], seed=7)


def test_render_of_the_trained_run(saved_run, tmp_path):
    from PIL import Image

    out = tmp_path / "run.gif"
    assert cli.main(["render", str(saved_run[0]), "--team", "0", "--out", str(out)]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == 51


def test_knn_run_transfers_to_a_larger_team(tmp_path):
    # A run trained with the 2-nearest-teammate observation keeps its input width for any team of > 2 robots.
    # Untrained parameters suffice to check the wiring; RNN-IMP's SND is 0 by construction (capabilities zeroed).
    overrides = dict(TINY, task={"neighbours": 2}, run=dict(TINY["run"], num_seeds=1))
    config = config_lib.build_config("qmix", "firefighting", "rnn-imp", overrides=overrides)
    algorithm = engine.build_algorithm(config)
    network = algorithm.agent_network
    params = jax.tree.map(lambda leaf: leaf[None], network.init(jax.random.PRNGKey(0)))
    run = evaluate.TrainedRun(tmp_path, config, algorithm, network, params, None, 0, 0)
    four = _team_file(tmp_path / "four.yaml", [[[0.3, 1.0], [0.2, 2.0], [0.1, 3.0], [0.25, 1.5]]])
    result = evaluate.evaluate_trained(run, str(four), episodes=2)
    assert result.info["team_size"] == 4 and result.info["trained_team_size"] == 3
    assert result.snd_matrix.shape == (1, 4, 4)
    assert result.per_seed["snd"][0] == 0.0
    with pytest.raises(ValueError, match="more than 2 robots"):
        evaluate.check_team_size(config, 3, 2)
    indv = config_lib.build_config("qmix", "firefighting", "indv", overrides=TINY)
    with pytest.raises(ValueError, match="indv"):
        evaluate.check_team_size(indv, 3, 4)


@pytest.mark.parametrize("change", ["failure", "battery-drain"])
def test_render_plays_the_episode_under_a_capability_change(change, tmp_path, monkeypatch):
    from cashmarl.evaluation import render
    from cashmarl.tasks.teams import builtin_teams

    recorded = {}

    def keep(env, record, label="", dpi=80):
        recorded.update(env=env, record=record, label=label)
        return []

    monkeypatch.setattr(render, "render_episode", keep)
    monkeypatch.setattr(render, "write_gif", lambda frames, out, fps=10.0: out)
    out = tmp_path / "changed.gif"
    assert cli.main(["render", "--policy", "expert", "--task", "mining", "--teams", "train", "--team", "0",
                     "--capability-change", change, "--out", str(out)]) == 0
    team = np.asarray(builtin_teams("mining", "train").teams[0])
    capabilities = np.asarray(recorded["record"].states.capabilities)  # [T+1, N, m], frame 0 = reset
    np.testing.assert_allclose(capabilities[0], team)
    if change == "failure":
        at = recorded["env"].at_step  # the change follows the step that reaches at_step
        np.testing.assert_allclose(capabilities[at - 1], team)
        hit = ~np.isclose(capabilities[at], team).all(axis=-1)
        assert hit.sum() == 1  # one robot
        np.testing.assert_allclose(capabilities[at][hit], team[hit] * 0.25, rtol=1e-6)
        np.testing.assert_allclose(capabilities[-1], capabilities[at])  # once
    else:
        rate = recorded["env"].change.factor
        np.testing.assert_allclose(capabilities[5], team * rate ** 5, rtol=1e-5)
    assert recorded["label"].endswith(change)
