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

_CACHE_DIR = Path(__file__).resolve().parent.parent / ".pytest_cache" / "jax_compilation_cache"
_CACHE_DIR.mkdir(parents=True, exist_ok=True)

jax.config.update("jax_compilation_cache_dir", os.fspath(_CACHE_DIR))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
