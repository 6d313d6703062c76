"""The package's layers import one way only (docs/architecture.md): the import-linter contract in pyproject.toml."""

from __future__ import annotations

from pathlib import Path

import pytest

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def _quiet_lint_imports(monkeypatch):
    # lint_imports calls logging.config.dictConfig, which closes every existing logging handler, pytest's capture
    # handlers included ("I/O operation on closed file" once another test module ran in the process).
    from importlinter import cli

    monkeypatch.setattr(cli, "_configure_logging", lambda verbose: None)
    return cli.lint_imports


def test_imports_follow_the_layers(capsys, monkeypatch):
    pytest.importorskip("importlinter", reason="the dev extra installs import-linter")
    lint_imports = _quiet_lint_imports(monkeypatch)

    status = lint_imports(config_filename=str(PYPROJECT), cache_dir=None, no_logo=True)
    report = capsys.readouterr().out
    assert status == 0, report
    assert "cashmarl layers KEPT" in report


def test_the_contract_rejects_an_upward_import(tmp_path, monkeypatch, capsys):
    # A copy of the package in which a task imports the evaluation layer must break the contract.
    pytest.importorskip("importlinter", reason="the dev extra installs import-linter")
    import shutil

    import cashmarl

    lint_imports = _quiet_lint_imports(monkeypatch)

    copy = tmp_path / "src" / "cashmarl"
    shutil.copytree(Path(cashmarl.__file__).parent, copy, ignore=shutil.ignore_patterns("__pycache__", "data"))
    with open(copy / "tasks" / "mpe.py", "a") as handle:
        handle.write("\nfrom cashmarl.evaluation import stats  # noqa: E402,F401\n")
    monkeypatch.syspath_prepend(str(tmp_path / "src"))
    for name in [m for m in __import__("sys").modules if m == "cashmarl" or m.startswith("cashmarl.")]:
        monkeypatch.delitem(__import__("sys").modules, name)
    status = lint_imports(config_filename=str(PYPROJECT), cache_dir=None, no_logo=True)
    report = capsys.readouterr().out
    assert status != 0
    assert "cashmarl.tasks is not allowed to import cashmarl.evaluation" in report
