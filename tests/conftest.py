"""Test-suite settings shared by every test module.

Compilation dominates this suite's run time on a CPU, and several modules build identical XLA programs (the same tiny
training configuration, the same env step) from different Python closures, which the in-process jit cache cannot
share. JAX's persistent compilation cache keys programs by their HLO, so the second module to build a program loads
it instead of compiling it. The cache lives in the pytest cache folder (ignored by git) and is shared by xdist
workers.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax
import pytest

# LLVM at -O0 for every program the suite compiles, in this process and in the `cashmarl` commands it runs: the
# suite's programs are tiny, so compiling is most of their cost and -O0 roughly halves it (a MAPPO CASH chunk of
# the tiny config: 20.5 s at -O2, 16.7 s at -O1, 11.6 s at -O0, one after the other in one process beside two
# training jobs). Numbers change only where multiply-adds contract differently, which every comparison here
# tolerates. XLA reads the flag when the CPU backend starts, which is after this file runs. A user's own XLA_FLAGS
# level is kept.
if "--xla_backend_optimization_level=" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0").strip()

_CACHE_DIR = Path(__file__).resolve().parent.parent / ".pytest_cache" / "jax_compilation_cache"
_CACHE_DIR.mkdir(parents=True, exist_ok=True)

jax.config.update("jax_compilation_cache_dir", os.fspath(_CACHE_DIR))
# `cashmarl` commands run by tests in subprocesses use the same folder, never the user's ~/.cache/cashmarl/xla
os.environ["CASHMARL_COMPILATION_CACHE"] = os.fspath(_CACHE_DIR)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


# One tiny trained QMIX run (2 seeds, one checkpoint), trained once per session for the bad-input catalogue and the
# damaged-checkpoint tests; the same settings as test_eval_cli's run, so the persistent cache shares its programs.
# Tests must not modify it: copy it first (shutil.copytree) to damage it.
TINY_QMIX = {
    "network": {"hidden_dim": 8, "hyper_hidden_dim": 4},
    "algorithm": {"num_envs": 4, "buffer_size": 16, "batch_size": 4},
    "run": {"total_timesteps": 400, "num_seeds": 2, "eval_interval": 0, "eval_episodes": 4, "progress": False,
            "tensorboard": False, "checkpoint_interval": 0},
}


@pytest.fixture(scope="session")
def tiny_qmix_run(tmp_path_factory):
    from cashmarl.training import config as config_lib
    from cashmarl.training import engine

    root = tmp_path_factory.mktemp("tiny-qmix") / "run"
    config = config_lib.build_config("qmix", "firefighting", "cash", overrides=TINY_QMIX)
    engine.train_from_config(config, run_dir=root)
    return root
