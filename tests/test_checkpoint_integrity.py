"""Damaged checkpoints: random bytes at several offsets, truncation, a missing file.

``cashmarl eval``, ``cashmarl.load_policy`` and ``cashmarl render`` refuse a damaged checkpoint in one line naming it
(never load garbage); ``cashmarl train --resume`` falls back to the newest intact checkpoint with a one-line warning
and ends with the numbers of an uninterrupted run; a finished run is not touched by ``--resume``.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import cashmarl
from cashmarl import cli
from cashmarl.training import engine
from cashmarl.training.checkpoint import DAMAGED_DIR
from cashmarl.training.logging import read_metrics

import test_engine  # noqa: F401  registers the toy algorithm ("toy") used for the resume tests
from test_engine import ToyAlgorithm, metric_rows, toy_config


def _data_files(step_dir: Path) -> list[Path]:
    """The state item's data files (orbax OCDBT), largest first: the largest holds most arrays (some small ones are
    index nodes a restore need not read; damage there changes no restored array, which the digests confirm)."""
    files = [p for p in (step_dir / "state").rglob("*") if p.is_file() and p.parent.name == "d"]
    assert files, f"no array data files under {step_dir}"
    return sorted(files, key=lambda p: p.stat().st_size, reverse=True)


def _random_bytes(path: Path, fraction: float, count: int = 64, seed: int = 0) -> None:
    data = bytearray(path.read_bytes())
    offset = min(int(len(data) * fraction), len(data) - count)
    replacement = np.random.default_rng(seed).integers(0, 256, count, dtype=np.uint8).tobytes()
    if data[offset:offset + count] == replacement:  # pragma: no cover - 2^-512
        replacement = bytes(b ^ 0xFF for b in replacement)
    data[offset:offset + count] = replacement
    path.write_bytes(bytes(data))


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


DAMAGES = {
    "random-bytes-at-10%": lambda step: _random_bytes(_data_files(step)[0], 0.1),
    "random-bytes-at-50%": lambda step: _random_bytes(_data_files(step)[0], 0.5, seed=1),
    "random-bytes-at-90%": lambda step: _random_bytes(_data_files(step)[0], 0.9, seed=2),
    "random-bytes-at-25%-few": lambda step: _random_bytes(_data_files(step)[0], 0.25, count=4, seed=3),
    "truncated": lambda step: _truncate(_data_files(step)[0]),
    "missing-file": lambda step: _data_files(step)[0].unlink(),
}


# The toy algorithm's state is a few numbers, so which data file holds them is not known: damage every data file.
RESUME_DAMAGES = {
    "random-bytes": lambda step: [_random_bytes(f, 0.5, count=min(16, f.stat().st_size)) for f in _data_files(step)],
    "truncated": lambda step: [_truncate(f) for f in _data_files(step)],
    "missing-files": lambda step: [f.unlink() for f in _data_files(step)],
}


def _digest_tree(root: Path) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _one_line(err: str, prefix: str = "cashmarl: error: ") -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(prefix), err
    return lines[0]


# ------------------------------------------------------------------------------------------------ eval / load


@pytest.fixture(scope="module")
def damaged_runs(tiny_qmix_run, tmp_path_factory):
    """One damaged copy of the tiny trained run per kind of damage."""
    root = tmp_path_factory.mktemp("damaged")
    runs = {}
    for name, damage in DAMAGES.items():
        copy = root / name
        shutil.copytree(tiny_qmix_run, copy)
        (step,) = [p for p in (copy / "checkpoints").iterdir() if p.name.isdigit()]
        damage(step)
        runs[name] = copy
    return runs


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_eval_load_policy_and_render_refuse_a_damaged_checkpoint(damage, damaged_runs, tmp_path, capsys):
    run = damaged_runs[damage]
    before = _digest_tree(run)
    out = tmp_path / "results.json"
    assert cli.main(["eval", str(run), "--json", str(out)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "corrupt" in line and str(run / "checkpoints") in line, line
    with pytest.raises(ValueError, match="corrupt") as error:
        cashmarl.load_policy(run)
    assert "\n" not in str(error.value) and str(run / "checkpoints") in str(error.value)
    assert cli.main(["render", str(run), "--out", str(tmp_path / "x.gif")]) == 2
    assert "corrupt" in _one_line(capsys.readouterr().err)
    assert not out.exists() and not (tmp_path / "x.gif").exists() and _digest_tree(run) == before


def test_the_intact_run_loads(tiny_qmix_run):
    # The same loader accepts the undamaged original (the refusals above are about the damage).
    policy = cashmarl.load_policy(tiny_qmix_run, seed=1)
    assert policy.seed == 1


# ------------------------------------------------------------------------------------------------ resume


@pytest.fixture(scope="module")
def uninterrupted_toy(tmp_path_factory):
    config = toy_config()
    run_dir = tmp_path_factory.mktemp("toy-integrity") / "full"
    engine.run(ToyAlgorithm(config), config, run_dir=run_dir)
    return run_dir


def _killed_toy_run(run_dir: Path) -> list[int]:
    """A toy run stopped after 5 chunks (25 updates): checkpoints at updates 10 and 20 (keep 2)."""
    config = toy_config()
    engine.run(ToyAlgorithm(config), config, run_dir=run_dir, stop_after_chunks=5)
    steps = sorted(int(p.name) for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit())
    assert steps == [10, 20]
    return steps


@pytest.mark.parametrize("damage", list(RESUME_DAMAGES))
def test_resume_falls_back_to_the_newest_intact_checkpoint(damage, uninterrupted_toy, tmp_path, capsys):
    run_dir = tmp_path / "run"
    _killed_toy_run(run_dir)
    RESUME_DAMAGES[damage](run_dir / "checkpoints" / "20")
    capsys.readouterr()
    assert cli.main(["train", "--resume", str(run_dir), "--no-progress"]) == 0
    err = capsys.readouterr().err
    warning = _one_line(err, prefix="cashmarl: warning: ")
    assert "checkpoints/20" in warning and "corrupt" in warning and "from checkpoint 10" in warning, warning
    # Training went on from update 10 and ends with exactly the uninterrupted run's metrics.
    assert metric_rows(run_dir / "metrics.csv") == metric_rows(uninterrupted_toy / "metrics.csv")
    final = json.loads((run_dir / "final_eval.json").read_text())
    assert final == {**json.loads((uninterrupted_toy / "final_eval.json").read_text()), "wall_s": final["wall_s"]}
    assert (run_dir / DAMAGED_DIR / "20").is_dir()  # set aside, not deleted


def test_resume_with_every_checkpoint_damaged_is_one_line_and_changes_nothing(tmp_path, capsys):
    run_dir = tmp_path / "run"
    for step in _killed_toy_run(run_dir):
        RESUME_DAMAGES["truncated"](run_dir / "checkpoints" / str(step))
    before = _digest_tree(run_dir)
    capsys.readouterr()
    assert cli.main(["train", "--resume", str(run_dir), "--no-progress"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "checkpoints/20" in line and "corrupt too" in line and "--overwrite" in line, line
    assert _digest_tree(run_dir) == before


def test_resume_of_a_finished_run_says_so_and_does_nothing(uninterrupted_toy, tmp_path, capsys):
    run_dir = tmp_path / "finished"
    shutil.copytree(uninterrupted_toy, run_dir)
    before = {p: p.stat().st_mtime_ns for p in run_dir.rglob("*")}
    assert cli.main(["train", "--resume", str(run_dir), "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert "already finished" in captured.err and "nothing to resume" in captured.err
    assert "unseen test teams (OOD)" in captured.out  # its final numbers, read from final_eval.json
    assert {p: p.stat().st_mtime_ns for p in run_dir.rglob("*")} == before
    assert len(read_metrics(run_dir / "metrics.csv")) == len(read_metrics(uninterrupted_toy / "metrics.csv"))
