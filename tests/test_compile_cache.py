"""The command line's persistent compilation cache (cashmarl.training.compile_cache): which folder each value of
CASHMARL_COMPILATION_CACHE selects, that a second process loads the first one's program instead of compiling it and
computes the same numbers, and one-line errors for bad values."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import pytest

from cashmarl import cli
from cashmarl.training import compile_cache


@pytest.mark.parametrize("value", [None, "", "on", "ON", "1", "true", "yes", " on "])
def test_on_values_pick_the_xdg_cache_folder(monkeypatch, tmp_path, value):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert compile_cache.resolve(value) == tmp_path / "xdg" / "cashmarl" / "xla"


def test_without_xdg_the_default_is_under_home(monkeypatch, tmp_path):
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert compile_cache.resolve(None) == tmp_path / ".cache" / "cashmarl" / "xla"


@pytest.mark.parametrize("value", ["off", "OFF", "0", "false", "no"])
def test_off_values_turn_it_off(value):
    assert compile_cache.resolve(value) is None


def test_a_folder_value_is_that_folder(tmp_path):
    assert compile_cache.resolve(str(tmp_path / "mine")) == tmp_path / "mine"


def test_a_file_is_refused_with_the_value_named(tmp_path):
    target = tmp_path / "a_file"
    target.write_text("x")
    with pytest.raises(ValueError, match=r"CASHMARL_COMPILATION_CACHE=.*a_file.* is a file; allowed: on, off"):
        compile_cache.resolve(str(target))


def test_negative_threshold_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"min_compile_time_s=-1 must be >= 0"):
        compile_cache.enable(tmp_path, min_compile_time_s=-1)


def test_a_cache_configured_already_is_kept(monkeypatch, tmp_path):
    # this test session configures JAX's cache (conftest); a command must not move it elsewhere
    configured = jax.config.jax_compilation_cache_dir
    assert configured
    monkeypatch.setenv("CASHMARL_COMPILATION_CACHE", str(tmp_path / "elsewhere"))
    assert compile_cache.enable_from_environment() == Path(configured)
    assert jax.config.jax_compilation_cache_dir == configured
    assert not (tmp_path / "elsewhere").exists()


def test_cli_reports_a_bad_value_in_one_line(monkeypatch, tmp_path, capsys):
    target = tmp_path / "a_file"
    target.write_text("x")
    monkeypatch.setenv("CASHMARL_COMPILATION_CACHE", str(target))
    assert cli.main(["eval", str(tmp_path / "no_such_run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "CASHMARL_COMPILATION_CACHE" in err[0] and "is a file" in err[0], err


_PROGRAM = textwrap.dedent("""
    import json, sys
    import jax, jax.numpy as jnp
    from cashmarl.training import compile_cache
    hits = []
    jax.monitoring.register_event_listener(
        lambda event, **kw: hits.append(event) if event == "/jax/compilation_cache/cache_hits" else None)
    folder = compile_cache.enable_from_environment()
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)  # cache even this small program
    def program(x):
        return jax.lax.scan(lambda c, _: (jnp.tanh(c @ c.T @ c + 0.1), c.sum()), x, None, length=20)
    out = jax.jit(program)(jnp.linspace(-1.0, 1.0, 64).reshape(8, 8))
    print(json.dumps({"folder": str(folder), "hits": len(hits),
                      "out": [float(v) for v in jax.tree.leaves(jax.tree.map(lambda a: a.sum(), out))]}))
""")


def _run_program(env):
    done = subprocess.run([sys.executable, "-c", _PROGRAM], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_second_process_loads_the_program_and_computes_the_same(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
    env["CASHMARL_COMPILATION_CACHE"] = str(tmp_path / "cache")
    cold = _run_program(env)
    entries = sorted(p.name for p in (tmp_path / "cache").iterdir())
    assert cold["folder"] == str(tmp_path / "cache") and cold["hits"] == 0 and entries
    warm = _run_program(env)
    assert warm["hits"] >= 1, "the second process compiled again instead of loading the cached program"
    assert warm["out"] == cold["out"]
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == entries  # nothing new written

    env["CASHMARL_COMPILATION_CACHE"] = "off"
    off = _run_program(env)
    assert off["folder"] == "None" and off["hits"] == 0 and off["out"] == cold["out"]
