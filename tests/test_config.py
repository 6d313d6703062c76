"""Typed config: presets, overrides, YAML round trip, and one-line rejection of bad settings."""

import pytest

from cashmarl.training import config as C


def test_qmix_presets_use_the_paper_hyperparameters_and_widths():
    cash = C.build_config("qmix", "firefighting", "cash")
    assert (cash.network.hidden_dim, cash.network.hyper_hidden_dim) == (64, 32)
    qc = cash.algorithm
    assert (qc.num_envs, qc.batch_size, qc.buffer_size, qc.lr, qc.gamma, qc.td_lambda) == (8, 32, 5000, 0.005, 0.9, 0.6)
    assert (qc.max_grad_norm, qc.target_update_interval, qc.adam_eps, qc.weight_decay) == (25.0, 200, 1e-3, 1e-5)
    assert qc.epsilon_anneal_transitions == 800_000 and cash.run.total_timesteps == 5_000_000
    assert C.build_config("qmix", "mining", "rnn-exp").network.hidden_dim == 128
    # INDV / RNN-ID: one fixed team per seed (paper appendix; known_bugs #57-58)
    assert C.build_config("qmix", "firefighting", "indv").task.team_sampling == "fixed-per-seed"
    assert C.build_config("qmix", "firefighting", "rnn-id").task.team_sampling == "fixed-per-seed"
    assert C.build_config("qmix", "firefighting", "rnn-imp").task.team_sampling == "resample"


def test_overrides_parse_and_apply_with_types():
    overrides = C.parse_overrides(["algorithm.lr=0.001", "run.num_seeds=3", "run.total_timesteps=2e5",
                                   "network.layer_norm=false", "task.num_agents=null"])
    config = C.build_config("qmix", "firefighting", "cash", overrides=overrides)
    assert config.algorithm.lr == 0.001 and config.run.num_seeds == 3
    assert config.run.total_timesteps == 200_000 and isinstance(config.run.total_timesteps, int)
    assert config.network.layer_norm is False and config.task.num_agents is None
    assert config.algorithm.batch_size == 32  # untouched keys keep the preset


def test_an_override_under_a_value_is_refused_with_one_line():
    assert C.parse_overrides(["run.seed=1", "run.num_seeds=2"]) == {"run": {"seed": 1, "num_seeds": 2}}
    with pytest.raises(ValueError, match=r"^override 'run.seed.x=2' conflicts with an earlier override$"):
        C.parse_overrides(["run.seed=1", "run.seed.x=2"])


def test_yaml_round_trip_is_exact():
    config = C.build_config("qmix", "mining", "rnn-imp", overrides={"run": {"seed": 7}})
    assert C.load_yaml(C.dump_yaml(config)) == config


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"run": {"num_seedz": 3}}, "unknown config key run.'num_seedz'"),
        ({"algorithm": {"learning_rate": 1}}, "unknown config key algorithm.'learning_rate'"),
        ({"run": {"num_seeds": "ten"}}, "run.num_seeds: expected int"),
        ({"run": {"num_seeds": 2.5}}, "run.num_seeds: expected int"),
        ({"network": {"layer_norm": "yes"}}, "network.layer_norm: expected bool"),
        ({"task": {"team_sampling": "sometimes"}}, "task.team_sampling"),
        ({"run": {"num_seeds": 0}}, "run.num_seeds must be > 0"),
        ({"algorithm": {"batch_size": 64, "buffer_size": 32}}, "batch_size=64 exceeds"),
        ({"algorithm": {"gamma": 1.5}}, "algorithm.gamma must be in"),
        ({"run": {"num_seeds": 2, "seeds_per_program": 3}}, "seeds_per_program=3 exceeds"),
    ],
)
def test_bad_values_are_rejected_with_one_line(overrides, message):
    with pytest.raises(ValueError) as error:
        C.build_config("qmix", "firefighting", "cash", overrides=overrides)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_impossible_combinations_are_rejected():
    with pytest.raises(ValueError, match="indv.*fixed-per-seed"):
        C.build_config("qmix", "firefighting", "indv", overrides={"task": {"team_sampling": "resample"}})
    with pytest.raises(ValueError, match="rnn-id.*full observation"):
        C.build_config("qmix", "firefighting", "rnn-id", overrides={"task": {"num_agents": 12, "neighbours": 3}})
    with pytest.raises(ValueError, match="unknown architecture"):
        C.build_config("qmix", "firefighting", "hyper")
    with pytest.raises(ValueError, match="unknown task"):
        C.build_config("qmix", "soccer", "cash")
    with pytest.raises(ValueError, match="unknown algorithm 'sac'"):
        C.build_config("sac", "firefighting", "cash")


def test_help_text_lists_every_field_with_its_docstring():
    text = C.describe_fields(C.build_config("qmix", "firefighting", "cash"))
    assert "algorithm.epsilon_anneal_transitions [int] = 800000" in text
    assert "800,000 transitions" in text  # the field's docstring
    assert "run.seeds_per_program" in text and "task.team_sampling" in text
    docs = C.field_docs(C.RunConfig)
    assert all(docs[f] for f in ("total_timesteps", "num_seeds", "eval_interval"))


def test_agent_network_config_follows_the_section():
    config = C.build_config("qmix", "firefighting", "cash", overrides={"network": {"hidden_dim": 16}})
    net = C.agent_network_config(config)
    assert net.hidden_dim == 16 and net.hyper_hidden_dim == 32 and net.head == "q"


def test_config_differences_names_every_differing_field_in_key_order():
    had = {"algo": "qmix", "task": {"name": "mining", "train_teams": "train"}, "run": {"seed": 0}}
    wants = {"algo": "qmix", "task": {"name": "mining", "train_teams": "train-feasible"}, "run": {"seed": 1, "x": 2}}
    assert C.config_differences(had, wants) == [
        ("run.seed", 0, 1), ("run.x", None, 2), ("task.train_teams", "train", "train-feasible")]
    assert C.config_differences(had, had) == []
