"""The training engine on a toy algorithm (no env, tiny programs): determinism, resume equivalence after a stop or a
SIGKILL, seed grouping, checkpoint errors, 2-device sharding, make_train."""

import json
import os
import signal
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.training import config as C
from cashmarl.training import engine
from cashmarl.training.checkpoint import CheckpointError, Checkpointer
from cashmarl.training.logging import read_metrics


@dataclass(frozen=True)
class ToyConfig:
    """A noisy quadratic: enough state (params, optimiser-like momentum, RNG, counter) to test the engine."""

    lr: float = 0.1
    """Step size."""
    noise: float = 0.1
    """Gradient noise scale."""


class ToyAlgorithm:
    env_steps_per_update = 10

    def __init__(self, config):
        self.config = config
        self.programs = engine.ProgramCache()
        self.lr = config.algorithm.lr
        self.noise = config.algorithm.noise

    def init(self, key, seed):
        key_w, key_run = jax.random.split(key)
        return {"w": jax.random.normal(key_w, (3,)), "momentum": jnp.zeros(3), "rng": key_run,
                "update": jnp.zeros((), jnp.int32)}

    def update(self, state):
        rng, key = jax.random.split(state["rng"])
        grad = state["w"] - 1.0 + self.noise * jax.random.normal(key, (3,))
        momentum = 0.9 * state["momentum"] + grad
        w = state["w"] - self.lr * momentum
        new = {"w": w, "momentum": momentum, "rng": rng, "update": state["update"] + 1}
        return new, {"loss": jnp.sum((w - 1.0) ** 2), "grad": grad.mean()}

    def evaluate(self, state, key):
        noise = 0.01 * jax.random.normal(key)
        return {"eval_id/success": jnp.exp(-jnp.sum((state["w"] - 1.0) ** 2)) + noise,
                "eval_ood/success": jnp.exp(-jnp.sum((state["w"] - 0.5) ** 2)) + noise}

    def policy(self):
        return (lambda state: state["w"]), None


C.register_algorithm(C.AlgorithmEntry(name="toy", config_cls=ToyConfig, build=ToyAlgorithm))


def toy_config(**run):
    defaults = dict(total_timesteps=400, eval_interval=100, chunk_updates=5, checkpoint_interval=100, num_seeds=2,
                    progress=False, tensorboard=False)
    return C.from_dict({"algo": "toy", "run": {**defaults, **run}})


@pytest.fixture(scope="module")
def toy():
    config = toy_config()
    algorithm = ToyAlgorithm(config)
    return config, algorithm


def metric_rows(path):
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in read_metrics(path)]


@pytest.fixture(scope="module")
def uninterrupted(toy, tmp_path_factory):
    config, algorithm = toy
    run_dir = tmp_path_factory.mktemp("toy") / "full"
    result = engine.run(algorithm, config, run_dir=run_dir)
    return result, run_dir


def test_run_writes_the_run_folder(uninterrupted):
    result, run_dir = uninterrupted
    assert result.updates_done == 40 and not result.stopped_early
    assert C.load_yaml(str(run_dir / "config.yaml")).algo == "toy"
    rows = metric_rows(run_dir / "metrics.csv")
    # one row per seed at update 0 (initial eval) and after each of the 8 chunks
    assert [int(r["update"]) for r in rows][::2] == [0, 5, 10, 15, 20, 25, 30, 35, 40]
    evaluated = [int(r["update"]) for r in rows if r["eval_id/success"]]
    assert sorted(set(evaluated)) == [0, 10, 20, 30, 40]  # every 100 env steps = 10 updates
    final = json.loads((run_dir / "final_eval.json").read_text())
    assert final["env_steps"] == 400 and len(final["metrics"]["eval_id/success"]["per_seed"]) == 2
    # the toy learns: its final loss is small and the ID success matches the last eval row
    assert float(rows[-1]["train/loss"]) < 0.2 * float(rows[2]["train/loss"])
    assert final["metrics"]["eval_id/success"]["per_seed"][1] == pytest.approx(float(rows[-1]["eval_id/success"]))


def test_same_seed_gives_identical_metrics(toy, uninterrupted, tmp_path):
    config, algorithm = toy
    engine.run(algorithm, config, run_dir=tmp_path / "again")
    assert metric_rows(tmp_path / "again" / "metrics.csv") == metric_rows(uninterrupted[1] / "metrics.csv")
    other = engine.run(algorithm, toy_config(seed=1), run_dir=None)
    assert other.final_eval["metrics"]["eval_id/success"]["per_seed"] != \
        uninterrupted[0].final_eval["metrics"]["eval_id/success"]["per_seed"]


def test_resume_after_a_stop_matches_the_uninterrupted_run(toy, uninterrupted, tmp_path):
    config, algorithm = toy
    run_dir = tmp_path / "killed"
    partial = engine.run(algorithm, config, run_dir=run_dir, stop_after_chunks=3)  # checkpoint at 10; rows to 15
    assert partial.stopped_early and not (run_dir / "final_eval.json").exists()
    resumed = engine.run(algorithm, config, run_dir=run_dir, resume=True)
    assert resumed.updates_done == 40
    assert metric_rows(run_dir / "metrics.csv") == metric_rows(uninterrupted[1] / "metrics.csv")
    assert json.loads((run_dir / "final_eval.json").read_text())["metrics"] == uninterrupted[0].final_eval["metrics"]


def test_resume_with_another_checkpoint_cadence_matches_the_uninterrupted_run(toy, uninterrupted, tmp_path):
    """The cadence (and what a run logs) may change on resume: checkpoints fall on chunk ends and chunks do not
    depend on it, so the numbers stay the uninterrupted run's; config.yaml records the new cadence."""
    config, algorithm = toy
    run_dir = tmp_path / "killed"
    engine.run(algorithm, config, run_dir=run_dir, stop_after_chunks=3)  # checkpoint at update 10
    assert sorted(int(p.name) for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit()) == [10]
    # any other field is refused before anything changes
    with pytest.raises(ValueError, match="cannot change run.total_timesteps"):
        engine.resume(run_dir, overrides={"run": {"total_timesteps": 800}})
    assert C.load_yaml_file(run_dir / "config.yaml") == config
    resumed = engine.resume(run_dir, overrides={"run": {"checkpoint_interval": 50, "keep_checkpoints": 5}})
    assert resumed.updates_done == 40
    assert metric_rows(run_dir / "metrics.csv") == metric_rows(uninterrupted[1] / "metrics.csv")
    assert json.loads((run_dir / "final_eval.json").read_text())["metrics"] == uninterrupted[0].final_eval["metrics"]
    steps = sorted(int(p.name) for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit())
    assert steps == [10, 15, 20, 25, 30, 35, 40][-5:]  # every 5 updates (50 env steps) since the resume, 5 kept
    written = C.load_yaml_file(run_dir / "config.yaml")
    assert (written.run.checkpoint_interval, written.run.keep_checkpoints) == (50, 5)
    assert not C.result_differences(C.to_dict(written), C.to_dict(config))
    # a finished run is left as it is, config.yaml included
    again = engine.resume(run_dir, overrides={"run": {"checkpoint_interval": 200}})
    assert again.already_finished and C.load_yaml_file(run_dir / "config.yaml") == written


def test_non_result_settings_names_every_non_result_field():
    config = toy_config(checkpoint_interval=70, eval_snd=True)
    settings = C.non_result_settings(config)
    assert settings["run"]["checkpoint_interval"] == 70 and settings["run"]["eval_snd"] is True
    assert sorted(f"run.{key}" for key in settings["run"]) == sorted(C.NON_RESULT_FIELDS)
    assert C.apply_overrides(toy_config(), settings) == config


class _SlowClock:
    """A stand-in for the engine's ``time`` module whose clock runs 100 s per reading."""

    def __init__(self):
        self.now = 0.0

    def perf_counter(self):
        self.now += 100.0
        return self.now


def test_a_resumed_run_counts_the_wall_time_of_the_calls_before(toy, tmp_path, monkeypatch):
    config, algorithm = toy
    run_dir = tmp_path / "killed"
    with monkeypatch.context() as patch:
        patch.setattr(engine, "time", _SlowClock())  # the killed call "takes" hundreds of seconds
        engine.run(algorithm, config, run_dir=run_dir, stop_after_chunks=3)  # checkpoint at update 10
    killed = {int(r["update"]): float(r["wall_time_s"]) for r in read_metrics(run_dir / "metrics.csv")}
    at_checkpoint, at_kill = killed[10], killed[15]  # the checkpoint's meta was written between these two rows
    assert at_checkpoint >= 200.0
    start = engine.time.perf_counter()
    engine.run(algorithm, config, run_dir=run_dir, resume=True)  # the real clock: seconds
    this_call = engine.time.perf_counter() - start
    final = json.loads((run_dir / "final_eval.json").read_text())
    assert at_checkpoint < final["wall_s"] <= at_kill + this_call
    resumed = [float(r["wall_time_s"]) for r in read_metrics(run_dir / "metrics.csv") if int(r["update"]) > 10]
    assert resumed and min(resumed) > at_checkpoint and resumed == sorted(resumed)


def test_seed_results_do_not_depend_on_program_grouping(toy, uninterrupted):
    _, algorithm = toy
    grouped = engine.run(algorithm, toy_config(seeds_per_program=1), run_dir=None)
    np.testing.assert_allclose(
        grouped.final_eval["metrics"]["eval_id/success"]["per_seed"],
        uninterrupted[0].final_eval["metrics"]["eval_id/success"]["per_seed"],
        rtol=1e-6,
    )


def test_stop_metric_ends_the_run_at_the_first_evaluation_that_reaches_it(toy, uninterrupted, tmp_path):
    config, algorithm = toy
    rows = uninterrupted[0].rows
    evaluated = [(r["update"], float(np.mean(r["eval_id/success"]))) for r in rows if "eval_id/success" in r]
    # a threshold first reached at a later evaluation (not the start, not the end)
    threshold = (evaluated[1][1] + evaluated[2][1]) / 2
    assert evaluated[1][1] < threshold <= evaluated[2][1]
    stop_config = C.apply_overrides(config, {"run": {"stop_metric": "eval_id/success", "stop_at": threshold}})
    result = engine.run(algorithm, stop_config, run_dir=tmp_path / "stop")
    assert result.updates_done == evaluated[2][0] < uninterrupted[0].updates_done
    final = json.loads((tmp_path / "stop" / "final_eval.json").read_text())
    assert final["reached_stop_at"] is True and final["update"] == evaluated[2][0]
    assert final["metrics"]["eval_id/success"]["mean"] == pytest.approx(evaluated[2][1], rel=1e-6)
    never = C.apply_overrides(config, {"run": {"stop_metric": "eval_id/success", "stop_at": 2.0}})
    assert engine.run(algorithm, never).final_eval["reached_stop_at"] is False
    with pytest.raises(ValueError, match="run.stop_metric='eval_ood/fires'.*allowed: eval_id/success"):
        engine.run(algorithm, C.apply_overrides(config, {"run": {"stop_metric": "eval_ood/fires"}}))
    with pytest.raises(ValueError, match="must name an evaluation metric"):
        C.apply_overrides(config, {"run": {"stop_metric": "train/loss"}})


def test_time_limit_stops_at_the_first_chunk_end_with_an_evaluation_and_a_checkpoint(toy, tmp_path):
    config, algorithm = toy
    limited = C.apply_overrides(config, {"run": {"time_limit_s": 1e-9}})  # over as soon as the first chunk ends
    result = engine.run(algorithm, limited, run_dir=tmp_path / "limited")
    assert result.updates_done == 5 and not result.stopped_early  # one chunk of 5; eval_interval would be 10
    final = json.loads((tmp_path / "limited" / "final_eval.json").read_text())
    assert final["hit_time_limit"] is True and final["update"] == 5
    evaluated = [r for r in result.rows if "eval_id/success" in r]
    assert [r["update"] for r in evaluated] == [0, 5]
    assert final["metrics"]["eval_id/success"]["per_seed"] == pytest.approx(
        np.asarray(evaluated[-1]["eval_id/success"]).tolist())
    assert (tmp_path / "limited" / "checkpoints" / "5").is_dir()
    unlimited = engine.run(algorithm, config)
    assert unlimited.final_eval["hit_time_limit"] is False and unlimited.updates_done == 40
    with pytest.raises(ValueError, match="time_limit_s"):
        C.apply_overrides(config, {"run": {"time_limit_s": -1.0}})


def test_checkpoint_errors_are_one_line(toy, tmp_path):
    config, algorithm = toy
    run_dir = tmp_path / "run"
    engine.run(algorithm, config, run_dir=run_dir, stop_after_chunks=2)
    # a different config on resume
    changed = toy_config(total_timesteps=800)
    with pytest.raises(CheckpointError, match="different config.*run.total_timesteps"):
        engine.run(algorithm, changed, run_dir=run_dir, resume=True)
    # a damaged checkpoint
    step_dir = run_dir / "checkpoints" / "10"
    for path in step_dir.rglob("*"):
        if path.is_file() and path.stat().st_size > 0 and "meta" not in str(path):
            path.write_bytes(b"garbage")
    with pytest.raises(CheckpointError) as error:
        engine.run(algorithm, config, run_dir=run_dir, resume=True)
    assert "corrupt" in str(error.value) and "\n" not in str(error.value)
    # starting a second fresh run in an occupied folder
    with pytest.raises(ValueError, match="already holds a run"):
        engine.run(algorithm, config, run_dir=run_dir)


def test_make_train_runs_the_whole_loop_in_one_program(toy):
    config, algorithm = toy
    out = engine.make_train(config, algorithm)(jax.random.PRNGKey(3))
    assert out["metrics"]["loss"].shape == (40,) and int(out["train_state"]["update"]) == 40


SCRIPT_PRELUDE = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {tests!r})
    from test_engine import ToyAlgorithm, toy_config
    from cashmarl.training import engine
    """
)


@pytest.mark.timeout(120)
def test_resume_after_sigkill_matches_the_uninterrupted_run(uninterrupted, tmp_path):
    """A real ``kill -9`` of a training process (slowed down so the kill lands mid-run), then a resume."""
    run_dir = tmp_path / "sigkilled"
    script = SCRIPT_PRELUDE.format(tests=str(Path(__file__).parent)) + textwrap.dedent(
        f"""
        import time
        config = toy_config()
        algorithm = ToyAlgorithm(config)
        update = algorithm.update
        def slow_evaluate(state, key, _evaluate=algorithm.evaluate):
            return _evaluate(state, key)
        import cashmarl.training.logging as logging_module
        original_log = logging_module.MetricsLogger.log
        def slow_log(self, *args, **kwargs):
            original_log(self, *args, **kwargs)
            print("row", flush=True)
            time.sleep(0.4)
        logging_module.MetricsLogger.log = slow_log
        engine.run(algorithm, config, run_dir={str(run_dir)!r}, resume={{resume}})
        """
    )
    process = subprocess.Popen([sys.executable, "-c", script.replace("{resume}", "False")], stdout=subprocess.PIPE,
                               text=True)
    rows_seen = 0
    while rows_seen < 4:  # the initial row and 3 chunks: a checkpoint exists at update 10
        line = process.stdout.readline()
        assert line, "training process ended before it could be killed"
        rows_seen += line.startswith("row")
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert not (run_dir / "final_eval.json").exists()
    subprocess.run([sys.executable, "-c", script.replace("{resume}", "True")], check=True, capture_output=True)
    assert metric_rows(run_dir / "metrics.csv") == metric_rows(uninterrupted[1] / "metrics.csv")


@pytest.mark.timeout(120)
def test_seed_axis_shards_over_two_devices(uninterrupted):
    script = SCRIPT_PRELUDE.format(tests=str(Path(__file__).parent)) + textwrap.dedent(
        """
        import json, jax
        assert jax.device_count() == 2
        config = toy_config()
        result = engine.run(ToyAlgorithm(config), config, run_dir=None)
        devices = {d.id for leaf in jax.tree.leaves(result.states[0]) for d in leaf.devices()}
        print(json.dumps({"devices": sorted(devices),
                          "success": result.final_eval["metrics"]["eval_id/success"]["per_seed"]}))
        """
    )
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["devices"] == [0, 1]
    np.testing.assert_allclose(
        report["success"], uninterrupted[0].final_eval["metrics"]["eval_id/success"]["per_seed"], rtol=1e-5
    )


# ------------------------------------------------------------------------------------ run.select_metric


def _selected_by_hand(rows, metrics, num_seeds):
    """Per seed: (update, evaluation row) of the best score over the logged evaluations, ties to the later one."""
    best = [(-np.inf, None, None)] * num_seeds
    for row in rows:
        if metrics[0] not in row:
            continue
        for seed in range(num_seeds):
            score = np.mean([float(np.asarray(row[m])[seed]) for m in metrics])
            if score >= best[seed][0]:
                best[seed] = (score, row["update"], row)
    return best


def test_select_metric_reports_each_seeds_best_evaluation(toy, tmp_path):
    _, algorithm = toy
    # OOD success peaks while w passes 0.5 on its way to 1: the best OOD evaluation is not the last one.
    config = toy_config(select_metric="eval_ood/success", total_timesteps=600, eval_interval=50)
    result = engine.run(algorithm, config, run_dir=tmp_path / "select")
    best = _selected_by_hand(result.rows, ["eval_ood/success"], 2)
    final = json.loads((tmp_path / "select" / "final_eval.json").read_text())
    assert final["selected_update"] == [b[1] for b in best]
    assert final["selected_env_steps"] == [10 * b[1] for b in best]
    assert any(update < result.updates_done for update in final["selected_update"])  # selection did something
    for name in ("eval_id/success", "eval_ood/success"):
        expected = [float(np.asarray(b[2][name])[seed]) for seed, b in enumerate(best)]
        np.testing.assert_allclose(final["metrics"][name]["per_seed"], expected, rtol=1e-6)
    # a score that is the mean of two metrics
    both = C.apply_overrides(config, {"run": {"select_metric": "eval_id/success, eval_ood/success"}})
    two = engine.run(algorithm, both)
    assert two.final_eval["selected_update"] == [b[1] for b in _selected_by_hand(
        two.rows, ["eval_id/success", "eval_ood/success"], 2)]


def test_select_metric_params_and_resume(toy, tmp_path):
    _, algorithm = toy
    config = toy_config(select_metric="eval_ood/success", total_timesteps=600, eval_interval=50)
    full = engine.run(algorithm, config, run_dir=tmp_path / "full")
    partial = engine.run(algorithm, config, run_dir=tmp_path / "cut", stop_after_chunks=5)
    assert partial.stopped_early
    resumed = engine.run(algorithm, config, run_dir=tmp_path / "cut", resume=True)
    keep = ("metrics", "selected_update", "env_steps")
    assert {k: resumed.final_eval[k] for k in keep} == {k: full.final_eval[k] for k in keep}
    # the checkpoint's selected params are each seed's w at its selected update
    updates = full.final_eval["selected_update"]
    for seed, update in enumerate(updates):
        cut = engine.run(algorithm, toy_config(total_timesteps=10 * update, eval_interval=50), run_dir=None) \
            if update > 0 else None
        if cut is None:
            continue
        w_then = np.asarray(cut.states[0]["w"][seed])
        checkpointer = Checkpointer(tmp_path / "full" / "checkpoints")
        like = engine.checkpoint_item(config, cut.states, engine.selected_params_like(algorithm, cut.states))
        restored, meta = checkpointer.restore(like, engine.checkpoint_config(config))
        checkpointer.close()
        np.testing.assert_allclose(np.asarray(restored["selected"][0])[seed], w_then, rtol=1e-6)
        assert meta["selection"]["update"] == updates


def test_select_metric_must_be_an_evaluation_metric(toy):
    config, algorithm = toy
    with pytest.raises(ValueError, match="run.select_metric='eval_ood/fires'.*allowed: eval_id/success"):
        engine.run(algorithm, C.apply_overrides(config, {"run": {"select_metric": "eval_ood/fires"}}))
    with pytest.raises(ValueError, match="'train/loss' is not an evaluation metric"):
        C.apply_overrides(config, {"run": {"select_metric": "train/loss"}})
    with pytest.raises(ValueError, match="needs task.validation_teams"):
        C.apply_overrides(config, {"run": {"select_metric": "eval_val/success"}})


def test_a_checkpoint_written_before_a_config_field_existed_loads_with_that_field_at_its_default(tmp_path):
    """A run of an older cashmarl: its checkpoint's config record lacks an option added since. Restoring fills the
    option's default (``engine.completed_checkpoint_config``); a field that really differs is still refused."""
    import copy

    record = engine.checkpoint_config(C.build_config("dagger", "mining", "cash", preset_name="cpu"))
    older = copy.deepcopy(record)
    del older["algorithm"]["param_ema"]  # written before the option existed
    changed = copy.deepcopy(older)
    changed["algorithm"]["lr"] = 1.0
    state = {"w": jnp.arange(3.0)}
    checkpointer = Checkpointer(tmp_path / "checkpoints")
    try:
        checkpointer.save(1, state, {"config": older})
        checkpointer.save(2, state, {"config": changed})
        with pytest.raises(CheckpointError, match=r"differs in: algorithm.param_ema\)"):
            checkpointer.restore(state, record, update=1)
        restored, _ = checkpointer.restore(state, record, update=1, complete=engine.completed_checkpoint_config)
        np.testing.assert_array_equal(np.asarray(restored["w"]), np.arange(3.0))
        with pytest.raises(CheckpointError, match=r"differs in: algorithm.lr\)"):
            checkpointer.restore(state, record, update=2, complete=engine.completed_checkpoint_config)
    finally:
        checkpointer.close()
