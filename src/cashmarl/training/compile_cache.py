"""JAX's persistent compilation cache for the command line: a program compiled once is loaded from disk later.

XLA keys a compiled program by its HLO, compile options and versions, so a later process that builds the same
program (the same config with another seed, a resumed run, the next seed of ``benchmarks/seed_robustness.py``, a
second ``make quickstart``) loads the executable instead of compiling it again; the numbers are the same, as the
machine code is. ``cashmarl`` turns it on for every command (:func:`enable_from_environment`); the environment variable
``CASHMARL_COMPILATION_CACHE`` chooses the folder:

* unset, ``""``, ``on``, ``1``, ``true``, ``yes``: ``$XDG_CACHE_HOME/cashmarl/xla`` (default ``~/.cache/cashmarl/xla``);
* ``off``, ``0``, ``false``, ``no``: no cache (every process compiles);
* anything else: that folder (created if missing).

A JAX cache folder configured already (``JAX_COMPILATION_CACHE_DIR``, or ``jax.config.update`` before the command
runs) is kept as it is.

From Python, call :func:`enable` before the first compilation (JAX reads the setting once, when it first compiles).
Benchmarks that time compilation leave it off.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import jax

from cashmarl import errors

CACHE_ENV = "CASHMARL_COMPILATION_CACHE"
ON_VALUES = ("",) + errors.TRUE_WORDS
OFF_VALUES = errors.FALSE_WORDS
# JAX's own default: programs that compile faster than this are not worth a disk round trip
MIN_COMPILE_TIME_S = 1.0


def default_dir() -> Path:
    """``$XDG_CACHE_HOME/cashmarl/xla``, or ``~/.cache/cashmarl/xla``."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cashmarl" / "xla"


def _asks_default(value: str | None) -> bool:
    return value is None or value.strip().lower() in ON_VALUES


def resolve(value: str | None) -> Path | None:
    """The cache folder an environment value asks for (None: off); see the module docstring."""
    if _asks_default(value):
        return default_dir()
    if value.strip().lower() in OFF_VALUES:
        return None
    path = Path(value).expanduser()
    if path.exists() and not path.is_dir():
        raise ValueError(f"{CACHE_ENV}={value!r} is a file; allowed: on, off, or a folder for the compilation cache")
    return path


def enable(path: Path | str, min_compile_time_s: float = MIN_COMPILE_TIME_S) -> Path:
    """Caches every program that takes at least ``min_compile_time_s`` to compile in folder ``path`` (created)."""
    if min_compile_time_s < 0:
        raise ValueError(f"min_compile_time_s={min_compile_time_s!r} must be >= 0")
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", os.fspath(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", float(min_compile_time_s))
    return path


def enable_from_environment() -> Path | None:
    """Turns the cache on as ``CASHMARL_COMPILATION_CACHE`` says; returns its folder (None: off).

    A folder named in the variable that cannot be created is an error. When the *default* folder cannot be created
    (a read-only home), the command runs without a cache and says so on stderr.
    """
    value = os.environ.get(CACHE_ENV)
    path = resolve(value)  # a bad value is an error even where the next line keeps another folder
    configured = jax.config.jax_compilation_cache_dir
    if configured:  # JAX_COMPILATION_CACHE_DIR or jax.config.update by the caller: theirs wins
        return Path(configured)
    if path is None:
        return None
    try:
        return enable(path)
    except OSError as error:
        if not _asks_default(value):
            raise ValueError(f"{CACHE_ENV}={value!r}: cannot create the cache folder ({error.strerror}); "
                             "allowed: on, off, or a writable folder") from None
        print(f"cashmarl: compiling without a cache: cannot create {path} ({error.strerror}); set {CACHE_ENV} to "
              "a writable folder or to off", file=sys.stderr)
        return None
