"""The bad-input catalogue (docs/errors.md): every case is rejected with exactly one line naming the problem, exit
status 2, before any work, and leaves the file system exactly as it was.

Command-line cases run ``cashmarl.cli.main`` in-process (each real process would import JAX); a few run as real
processes to prove the exit status and the one line end to end. Python API cases check the one-line ``ValueError``.
NaN/inf rejection is generated from the config dataclasses, so a new float field is covered without a new line here.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import subprocess
import sys
import typing
from pathlib import Path

import pytest

import cashmarl
from cashmarl import cli
from cashmarl.training import config as config_lib

# ------------------------------------------------------------------------------------------------ the catalogue

TEAM_OK = "task: firefighting\nteam_size: 3\nteams:\n  - [{water_capacity: 0.3, acceleration: 1.0}, " \
          "{water_capacity: 0.2, acceleration: 2.0}, {water_capacity: 0.1, acceleration: 3.0}]\n"


def _inputs(root: Path) -> dict[str, str]:
    """Input files the cases point at (written once, before any snapshot)."""
    root.mkdir()
    files = {
        "binary.yaml": bytes(range(256)) * 4,
        "a_file": b"not a folder\n",
        "config_garbled.yaml": b"algo: qmix\nrun: {total_timesteps: [\n",
        "config_unknown.yaml": b"algo: qmix\nrun:\n  num_seedz: 3\n",
        "config_list.yaml": b"- 1\n- 2\n",
        "config_nan.yaml": b"algo: qmix\nalgorithm:\n  lr: .nan\n",
        "team_string.yaml": TEAM_OK.replace("0.3", "'0.3'").encode(),
        "team_negative.yaml": TEAM_OK.replace("0.3", "-0.3").encode(),
        "team_nan.yaml": TEAM_OK.replace("0.3", ".nan").encode(),
        "team_missing_field.yaml": TEAM_OK.replace("acceleration: 1.0", "speed: 1.0").encode(),
        "team_four.yaml": TEAM_OK.replace("team_size: 3", "team_size: 4").encode(),
        "team_garbled.json": b'{"task": "firefighting", "teams": [',
        "team.txt": TEAM_OK.encode(),
        "team_mining.yaml": TEAM_OK.replace("firefighting", "mining").encode(),
    }
    for name, data in files.items():
        (root / name).write_bytes(data)
    (root / "a_folder").mkdir()
    (root / "out.json").mkdir()  # a folder named like an output file
    return {name: str(root / name) for name in [*files, "a_folder", "out.json"]}


# (id, argv(run, inputs, here) -> list, text the one line must contain). `run` is a trained run folder, `inputs`
# the files above, `here` the (empty) working directory.
CLI_CASES = [
    # --- train: config values
    ("train-lr-nan", lambda r, f, h: ["train", "--set", "algorithm.lr=.nan"], "algorithm.lr=nan"),
    ("train-lr-inf", lambda r, f, h: ["train", "--set", "algorithm.lr=.inf"], "algorithm.lr=inf"),
    ("train-stop-at-minus-inf", lambda r, f, h: ["train", "--set", "run.stop_at=-.inf"], "run.stop_at=-inf"),
    ("train-hyper-init-nan", lambda r, f, h: ["train", "--set", "network.hyper_init_scale=.nan"],
     "network.hyper_init_scale=nan"),
    ("train-unknown-key", lambda r, f, h: ["train", "--set", "run.num_seedz=3"], "'num_seedz'"),
    ("train-wrong-type", lambda r, f, h: ["train", "--set", "run.num_seeds=ten"], "run.num_seeds"),
    ("train-zero-seeds", lambda r, f, h: ["train", "--set", "run.num_seeds=0"], "run.num_seeds must be > 0"),
    ("train-set-without-value", lambda r, f, h: ["train", "--set", "algorithm.lr"], "section.key=value"),
    ("train-unknown-section", lambda r, f, h: ["train", "--set", "optimiser.lr=1"], "'optimiser'"),
    ("train-unknown-algo", lambda r, f, h: ["train", "--algo", "ppo"], "unknown algorithm 'ppo'"),
    ("train-unknown-task", lambda r, f, h: ["train", "--task", "soccer"], "unknown task 'soccer'"),
    ("train-unknown-arch", lambda r, f, h: ["train", "--arch", "mlp"], "unknown architecture 'mlp'"),
    ("train-unknown-preset", lambda r, f, h: ["train", "--preset", "huge"], "unknown preset 'huge'"),
    ("train-literal", lambda r, f, h: ["train", "--set", "task.team_sampling=sometimes"], "task.team_sampling"),
    ("train-indv-resample", lambda r, f, h: ["train", "--arch", "indv", "--set", "task.team_sampling=resample"],
     "fixed-per-seed"),
    ("train-neighbours", lambda r, f, h: ["train", "--set", "task.num_agents=3", "--set", "task.neighbours=3"],
     "task.neighbours=3"),
    ("train-seeds-per-program", lambda r, f, h: ["train", "--set", "run.seeds_per_program=4"],
     "run.seeds_per_program=4"),
    ("train-batch-over-buffer", lambda r, f, h: ["train", "--set", "algorithm.batch_size=6000"], "batch_size"),
    ("train-dagger-expert-tie-break", lambda r, f, h: ["train", "--algo", "dagger", "--task", "mining", "--set",
                                                       "algorithm.expert_tie_break=arrival"],
     "algorithm.expert_tie_break='arrival'"),
    ("train-stop-metric-prefix", lambda r, f, h: ["train", "--set", "run.stop_metric=train/loss"], "train/loss"),
    ("train-stop-metric-typo", lambda r, f, h: ["train", "--set", "run.stop_metric=eval_ood/sucess",
                                                "--run-dir", str(Path(h) / "fresh")], "eval_ood/sucess"),
    ("train-unknown-train-teams", lambda r, f, h: ["train", "--set", "task.train_teams=nope",
                                                   "--run-dir", str(Path(h) / "fresh")], "'nope'"),
    ("train-missing-test-teams", lambda r, f, h: ["train", "--set", "task.test_teams=absent.yaml",
                                                  "--run-dir", str(Path(h) / "fresh")], "absent.yaml"),
    # --- train: flags
    ("train-timesteps-inf", lambda r, f, h: ["train", "--timesteps", "inf"], "--timesteps"),
    ("train-timesteps-nan", lambda r, f, h: ["train", "--timesteps", "nan"], "--timesteps"),
    ("train-timesteps-negative", lambda r, f, h: ["train", "--timesteps", "-5"], "--timesteps"),
    ("train-timesteps-fraction", lambda r, f, h: ["train", "--timesteps", "1.5"], "--timesteps"),
    ("train-timesteps-word", lambda r, f, h: ["train", "--timesteps", "lots"], "--timesteps"),
    ("train-seeds-word", lambda r, f, h: ["train", "--seeds", "three"], "--seeds"),
    ("train-unknown-flag", lambda r, f, h: ["train", "--sead", "1"], "--sead"),
    ("unknown-command", lambda r, f, h: ["trian"], "'trian'"),
    # --- train: files and folders
    ("train-run-dir-is-file", lambda r, f, h: ["train", "--run-dir", f["a_file"]], "is not a directory"),
    ("train-run-dir-under-file", lambda r, f, h: ["train", "--run-dir", f["a_file"] + "/run"], "is a file"),
    ("train-run-dir-unwritable", lambda r, f, h: ["train", "--run-dir", "/proc/cashmarl-test/run"], "cannot write"),
    ("train-run-dir-holds-run", lambda r, f, h: ["train", "--run-dir", r], "already holds a run"),
    ("train-config-missing", lambda r, f, h: ["train", "--config", str(Path(h) / "absent.yaml")],
     "--config"),
    ("train-config-binary", lambda r, f, h: ["train", "--config", f["binary.yaml"]], "not UTF-8"),
    ("train-config-folder", lambda r, f, h: ["train", "--config", f["a_folder"]], "is a directory"),
    ("train-config-garbled", lambda r, f, h: ["train", "--config", f["config_garbled.yaml"]], "does not parse"),
    ("train-config-unknown-key", lambda r, f, h: ["train", "--config", f["config_unknown.yaml"]], "'num_seedz'"),
    ("train-config-list", lambda r, f, h: ["train", "--config", f["config_list.yaml"]], "mapping"),
    ("train-config-nan", lambda r, f, h: ["train", "--config", f["config_nan.yaml"]], "algorithm.lr=nan"),
    ("train-config-contradicts-algo", lambda r, f, h: ["train", "--config", r + "/config.yaml", "--algo", "mappo"],
     "contradicts"),
    ("resume-missing", lambda r, f, h: ["train", "--resume", str(Path(h) / "absent")], "not a run folder"),
    ("resume-with-flags", lambda r, f, h: ["train", "--resume", r, "--seeds", "3"], "drop --seeds"),
    ("resume-set-result-field", lambda r, f, h: ["train", "--resume", r, "--set", "algorithm.lr=0.1"],
     "cannot change algorithm.lr"),
    # --- quickstart
    ("quickstart-timesteps-inf", lambda r, f, h: ["quickstart", "--timesteps", "inf"], "--timesteps"),
    ("quickstart-algo", lambda r, f, h: ["quickstart", "--algo", "bc"], "'bc'"),
    ("quickstart-dagger-partial-iteration", lambda r, f, h: ["quickstart", "--algo", "dagger", "--timesteps", "25000"],
     "whole iterations of 10,000 env steps"),
    ("quickstart-run-dir-unwritable", lambda r, f, h: ["quickstart", "--run-dir", "/proc/cashmarl-test/q"],
     "cannot write"),
    # --- eval
    ("eval-missing-run", lambda r, f, h: ["eval", str(Path(h) / "absent")], "does not exist"),
    ("eval-not-a-run", lambda r, f, h: ["eval", f["a_folder"]], "not a run folder"),
    ("eval-run-is-file", lambda r, f, h: ["eval", f["a_file"]], "is a file"),
    ("eval-no-such-update", lambda r, f, h: ["eval", r, "--update", "7"], "no checkpoint 7"),
    ("eval-negative-update", lambda r, f, h: ["eval", r, "--update", "-1"], "--update"),
    ("eval-zero-episodes", lambda r, f, h: ["eval", r, "--episodes", "0"], "--episodes"),
    ("eval-json-unwritable", lambda r, f, h: ["eval", r, "--json", "/proc/cashmarl-test.json"], "cannot write"),
    ("eval-json-extension", lambda r, f, h: ["eval", r, "--json", str(Path(h) / "out.txt")], ".json"),
    ("eval-json-missing-folder", lambda r, f, h: ["eval", r, "--json", str(Path(h) / "no" / "x.json")],
     "does not exist"),
    ("eval-json-is-folder", lambda r, f, h: ["eval", r, "--json", f["out.json"]], "is a directory"),
    ("eval-teams-name", lambda r, f, h: ["eval", r, "--teams", "tset"], "'tset'"),
    ("eval-teams-binary", lambda r, f, h: ["eval", r, "--teams", f["binary.yaml"]], "not UTF-8"),
    ("eval-teams-extension", lambda r, f, h: ["eval", r, "--teams", f["team.txt"]], "'.txt'"),
    ("eval-teams-other-task", lambda r, f, h: ["eval", r, "--teams", f["team_mining.yaml"]], "'mining'"),
    ("eval-teams-size", lambda r, f, h: ["eval", r, "--teams", f["team_four.yaml"]], "team_size is 4"),
    ("eval-teams-field", lambda r, f, h: ["eval", r, "--teams", f["team_missing_field.yaml"]], "'speed'"),
    ("eval-capability-change", lambda r, f, h: ["eval", r, "--capability-change", "meltdown"],
     "'meltdown' is not allowed; choose failure or battery-drain"),
    ("eval-member-orders", lambda r, f, h: ["eval", r, "--member-orders", "some"],
     "invalid choice: 'some' (choose from 'listed', 'all')"),
    # --- render
    ("render-fps-zero", lambda r, f, h: ["render", "--policy", "expert", "--task", "firefighting", "--fps", "0"],
     "--fps"),
    ("render-fps-nan", lambda r, f, h: ["render", "--policy", "expert", "--task", "firefighting", "--fps", "nan"],
     "--fps"),
    ("render-out-proc", lambda r, f, h: ["render", "--policy", "expert", "--task", "firefighting",
                                         "--out", "/proc/x.gif"], "cannot write"),
    ("render-out-extension", lambda r, f, h: ["render", "--policy", "expert", "--task", "firefighting",
                                              "--out", "x.png"], ".gif"),
    ("render-out-missing-folder", lambda r, f, h: ["render", "--policy", "expert", "--task", "firefighting",
                                                   "--out", "no/x.gif"], "does not exist"),
    ("render-policy", lambda r, f, h: ["render", "--policy", "random", "--task", "firefighting"], "'random'"),
    ("render-nothing", lambda r, f, h: ["render"], "give a run folder"),
    ("render-expert-no-task", lambda r, f, h: ["render", "--policy", "expert"], "--task"),
    ("render-expert-bad-task", lambda r, f, h: ["render", "--policy", "expert", "--task", "soccer"], "'soccer'"),
    ("render-team-index", lambda r, f, h: ["render", "--policy", "expert", "--task", "firefighting",
                                           "--team", "99"], "--team 99"),
    ("render-team-inline", lambda r, f, h: ["render", "--policy", "expert", "--task", "firefighting",
                                            "--team", "0.1,1;x,y"], "--team"),
    ("render-missing-run", lambda r, f, h: ["render", str(Path(h) / "absent")], "does not exist"),
    ("render-run-seed", lambda r, f, h: ["render", r, "--run-seed", "5"], "seed=5"),
    ("render-teams-nan", lambda r, f, h: ["render", r, "--teams", f["team_nan.yaml"]], "finite"),
    # --- reproduce
    ("reproduce-experiment", lambda r, f, h: ["reproduce", "table9", "--out", "results"], "'table9'"),
    ("reproduce-budget", lambda r, f, h: ["reproduce", "table1", "--budget", "tiny", "--out", "results"], "'tiny'"),
    ("reproduce-out-unwritable", lambda r, f, h: ["reproduce", "table1", "--out", "/proc/cashmarl-results"],
     "cannot write"),
    ("reproduce-out-is-file", lambda r, f, h: ["reproduce", "table1", "--out", f["a_file"]], "not a directory"),
    ("reproduce-out-parent", lambda r, f, h: ["reproduce", "table1", "--out", "no/such/results"], "does not exist"),
    ("reproduce-algos", lambda r, f, h: ["reproduce", "table1", "--algos", "ppo", "--out", "results"], "'ppo'"),
    ("reproduce-seeds", lambda r, f, h: ["reproduce", "table1", "--seeds", "0", "--out", "results"], "--seeds"),
    ("reproduce-no-out", lambda r, f, h: ["reproduce", "table1"], "--out"),
]


def _api_cases():
    from cashmarl.evaluation import evaluate
    from cashmarl.tasks.capability_changes import CapabilityChange

    return [
        ("make-unknown-teams", lambda r, f, h: cashmarl.make("firefighting", teams="nope"), "train, "),
        ("make-unknown-task", lambda r, f, h: cashmarl.make("soccer"), "'soccer'"),
        ("make-unknown-option", lambda r, f, h: cashmarl.make("mining", speed=2), "'speed'"),
        ("make-team-binary", lambda r, f, h: cashmarl.make("firefighting", teams=f["binary.yaml"]), "binary.yaml"),
        ("make-team-missing", lambda r, f, h: cashmarl.make("firefighting", teams=str(Path(h) / "absent.yaml")),
         "file not found"),
        ("make-team-folder", lambda r, f, h: cashmarl.make("firefighting", teams=f["a_folder"]), "a_folder"),
        ("make-team-string-number", lambda r, f, h: cashmarl.make("firefighting", teams=f["team_string.yaml"]),
         "must be numbers"),
        ("make-team-negative", lambda r, f, h: cashmarl.make("firefighting", teams=f["team_negative.yaml"]), ">= 0"),
        ("make-team-nan", lambda r, f, h: cashmarl.make("firefighting", teams=f["team_nan.yaml"]), "finite"),
        ("make-team-json", lambda r, f, h: cashmarl.make("firefighting", teams=f["team_garbled.json"]),
         "cannot parse JSON"),
        ("make-team-size", lambda r, f, h: cashmarl.make("firefighting", teams="train", num_agents=5),
         "num_agents=5"),
        ("load-policy-missing", lambda r, f, h: cashmarl.load_policy(str(Path(h) / "absent")), "does not exist"),
        ("load-policy-seed", lambda r, f, h: cashmarl.load_policy(r, seed=7), "seed=7"),
        ("load-policy-update", lambda r, f, h: cashmarl.load_policy(r, update=3), "no checkpoint 3"),
        ("load-run-not-a-run", lambda r, f, h: evaluate.load_run(f["a_folder"]), "not a run folder"),
        ("eval-run-capability-change", lambda r, f, h: evaluate.evaluate_run(r, capability_change="meltdown"),
         "capability change 'meltdown' is not allowed; choose failure or battery-drain"),
        ("eval-run-member-orders", lambda r, f, h: evaluate.evaluate_run(r, member_orders="some"),
         "member_orders='some' is not allowed; choose listed or all"),
        ("eval-run-changed-capability", lambda r, f, h: evaluate.evaluate_run(
            r, capability_change=CapabilityChange("battery_drain", ("speed",), 0.5)),
         "capability 'speed' is not one of firefighting's: water_capacity, acceleration"),
        ("load-policy-capability-change", lambda r, f, h: cashmarl.load_policy(r, capability_change="drain"),
         "capability change 'drain' is not allowed"),
        ("build-config-nan", lambda r, f, h: config_lib.build_config(
            "qmix", overrides={"algorithm": {"gamma": math.nan}}), "algorithm.gamma=nan"),
        ("build-config-task", lambda r, f, h: config_lib.build_config("qmix", "soccer"), "'soccer'"),
        ("load-yaml-missing", lambda r, f, h: config_lib.load_yaml(str(Path(h) / "absent.yaml")), "absent.yaml"),
    ]


# ------------------------------------------------------------------------------------------------ helpers


def _snapshot(*roots) -> dict:
    """Every file and folder under ``roots``: path -> (kind, size, mtime, content digest)."""
    state = {}
    for root in roots:
        for path in sorted(Path(root).rglob("*")):
            if path.is_dir():
                state[str(path)] = ("dir",)
            else:
                stat = path.stat()
                state[str(path)] = ("file", stat.st_size, stat.st_mtime_ns,
                                    hashlib.sha256(path.read_bytes()).hexdigest())
    return state


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    return _inputs(tmp_path_factory.mktemp("bad-inputs") / "inputs")


@pytest.fixture
def here(tmp_path, monkeypatch):
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    return work


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    assert lines[0].startswith("cashmarl: error: "), lines[0]
    return lines[0]


# ------------------------------------------------------------------------------------------------ tests


def test_the_catalogue_has_at_least_60_cases():
    assert len(CLI_CASES) + len(_api_cases()) >= 60
    ids = [case[0] for case in CLI_CASES] + [case[0] for case in _api_cases()]
    assert len(ids) == len(set(ids))


@pytest.mark.parametrize("argv, expected", [case[1:] for case in CLI_CASES], ids=[case[0] for case in CLI_CASES])
def test_command_line_rejects_with_one_line_and_touches_nothing(argv, expected, tiny_qmix_run, inputs, here, capsys):
    run = str(tiny_qmix_run)
    inputs_dir = Path(inputs["a_file"]).parent
    before = _snapshot(here, inputs_dir, tiny_qmix_run)
    status = cli.main(argv(run, inputs, str(here)))
    captured = capsys.readouterr()
    line = _one_error_line(captured.err)
    assert status == 2, line
    assert expected in line, line
    assert _snapshot(here, inputs_dir, tiny_qmix_run) == before, "the file system changed"
    assert not Path("/proc/cashmarl-test.json").exists()


@pytest.mark.parametrize("index", range(len(_api_cases())), ids=[case[0] for case in _api_cases()])
def test_python_api_rejects_with_one_line_and_touches_nothing(index, tiny_qmix_run, inputs, here):
    _, call, expected = _api_cases()[index]
    inputs_dir = Path(inputs["a_file"]).parent
    before = _snapshot(here, inputs_dir, tiny_qmix_run)
    with pytest.raises(ValueError) as error:
        call(str(tiny_qmix_run), inputs, str(here))
    message = str(error.value)
    assert "\n" not in message and expected in message, message
    assert _snapshot(here, inputs_dir, tiny_qmix_run) == before, "the file system changed"


def _float_fields():
    """(algo, "section.field") of every float-typed field of every section of every built-in algorithm's config."""
    out = []
    for algo in config_lib.available_algorithms():
        config = config_lib.default_config(algo)
        for section in ("task", "network", "algorithm", "run"):
            cls = type(getattr(config, section))
            hints = typing.get_type_hints(cls, globalns=vars(sys.modules[cls.__module__]))
            for f in dataclasses.fields(cls):
                hint = hints[f.name]
                if hint is float or float in typing.get_args(hint):
                    out.append((algo, f"{section}.{f.name}"))
    return out


FLOAT_FIELDS = _float_fields()


def test_every_algorithm_has_float_fields_to_check():
    algos = {algo for algo, _ in FLOAT_FIELDS}
    assert {"qmix", "mappo", "dagger"} <= algos
    assert ("qmix", "algorithm.lr") in FLOAT_FIELDS and ("qmix", "run.stop_at") in FLOAT_FIELDS


@pytest.mark.parametrize("algo, key", FLOAT_FIELDS, ids=[f"{a}-{k}" for a, k in FLOAT_FIELDS])
def test_nan_and_inf_are_refused_for_every_float_field(algo, key):
    section, name = key.split(".")
    for value in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError) as error:
            config_lib.build_config(algo, preset=False, overrides={section: {name: value}})
        assert f"{key}={value!r}" in str(error.value) and "finite" in str(error.value), str(error.value)
    # The same value as a command-line override (YAML .nan) is refused the same way.
    with pytest.raises(ValueError, match=f"{key}=nan"):
        config_lib.build_config(algo, preset=False, overrides=config_lib.parse_overrides([f"{key}=.nan"]))


def test_yaml_numbers_with_exponents_are_numbers(tmp_path):
    # PyYAML (YAML 1.1) reads 5e-1 and 1.0e30 as strings; team files and configs read them as the numbers they are.
    path = tmp_path / "team.yaml"
    path.write_text(TEAM_OK.replace("0.3", "5e-1").replace("3.0", "1.0e30"))
    env = cashmarl.make("firefighting", teams=str(path))
    assert env.teams.teams[0, 0, 0] == 0.5 and env.teams.teams[0, 2, 1] == 1e30
    config = config_lib.load_yaml("algo: qmix\nalgorithm:\n  lr: 5e-4\n")
    assert config.algorithm.lr == 5e-4


def test_debug_prints_the_traceback_then_the_one_line(capsys, monkeypatch):
    assert cli.main(["--debug", "train", "--timesteps", "inf"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith("cashmarl: error: argument --timesteps")
    assert cli.main(["train", "--timesteps", "inf"]) == 2  # and without --debug, again only the line
    assert "Traceback" not in _one_error_line(capsys.readouterr().err)
    monkeypatch.setenv("CASHMARL_DEBUG", "1")
    assert cli.main(["train", "--set", "algorithm.lr=.nan"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].endswith("algorithm.lr=nan is not allowed; it must be "
                                                                       "a finite number")


def _subprocess(argv):
    return subprocess.run([sys.executable, "-m", "cashmarl.cli", *argv], capture_output=True, text=True, timeout=120)


@pytest.mark.timeout(300)
def test_real_processes_exit_2_with_one_line_and_tracebacks_only_when_debugging(tmp_path):
    result = _subprocess(["train", "--timesteps", "inf", "--run-dir", str(tmp_path / "run")])
    assert result.returncode == 2 and "--timesteps" in _one_error_line(result.stderr)
    result = _subprocess(["render", "--policy", "expert", "--task", "firefighting", "--out", "/proc/x.gif",
                          "--debug"])
    assert result.returncode == 2 and "Traceback" in result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("cashmarl: error: --out '/proc/x.gif'")
    assert sorted(p.name for p in tmp_path.iterdir()) == []
