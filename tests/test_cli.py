"""The command line: one-line errors, resolved configs, help with field docs, a tiny train and its resume."""

import json

import pytest

from cashmarl import cli

def test_bad_input_is_one_line_with_exit_status_2(capsys):
    assert cli.main(["train", "--set", "run.num_seedz=2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cashmarl: error: unknown config key run.'num_seedz'") and "\n" not in err
    assert cli.main(["train", "--arch", "indv", "--set", "task.team_sampling=resample"]) == 2
    assert "fixed-per-seed" in capsys.readouterr().err
    assert cli.main(["train", "--resume", "/nonexistent/run"]) == 2
    assert "not a run folder" in capsys.readouterr().err
    assert cli.main(["train", "--resume", "x", "--seeds", "3"]) == 2
    assert "drop --seeds" in capsys.readouterr().err


def test_named_flags_and_sets_resolve_into_the_config(capsys):
    assert cli.main(["train", "--task", "mining", "--arch", "rnn-exp", "--seeds", "3", "--timesteps", "1e6",
                     "--set", "algorithm.lr=0.001", "--print-config"]) == 0
    text = capsys.readouterr().out
    from cashmarl.training import config as C

    config = C.load_yaml(text)
    assert (config.task.name, config.network.architecture, config.network.hidden_dim) == ("mining", "rnn-exp", 128)
    assert (config.run.num_seeds, config.run.total_timesteps, config.algorithm.lr) == (3, 1_000_000, 0.001)


def test_train_help_shows_every_field_docstring(capsys):
    with pytest.raises(SystemExit):
        cli.main(["train", "--help"])
    out = capsys.readouterr().out
    assert "--resume RUN_DIR" in out and "algorithm.td_lambda [float] = 0.6" in out
    assert "Decay the learning rate linearly" in out


@pytest.mark.timeout(120)
def test_train_then_resume_of_the_finished_run(tmp_path, capsys):
    # The CLI wiring on the engine's toy algorithm (registered by test_engine; QMIX itself is tested in test_qmix).
    import test_engine  # noqa: F401  registers "toy"

    run_dir = tmp_path / "run"
    args = ["train", "--algo", "toy", "--timesteps", "200", "--seeds", "2", "--run-dir", str(run_dir),
            "--no-progress", "--set", "run.eval_interval=100", "--set", "run.tensorboard=false"]
    assert cli.main(args) == 0
    first = capsys.readouterr().out
    assert "unseen test teams (OOD)" in first
    final = json.loads((run_dir / "final_eval.json").read_text())
    assert final["env_steps"] == 200 and len(final["metrics"]["eval_ood/success"]["per_seed"]) == 2
    # a second fresh train in the same folder is refused; resuming a finished run reproduces its final numbers
    assert cli.main(args) == 2
    assert "already holds a run" in capsys.readouterr().err
    (run_dir / "final_eval.json").unlink()
    assert cli.main(["train", "--resume", str(run_dir), "--no-progress"]) == 0  # display flags are allowed
    assert json.loads((run_dir / "final_eval.json").read_text())["metrics"] == final["metrics"]
