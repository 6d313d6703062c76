"""File input and output: atomic writes, output paths checked before any work, text and YAML read with clear errors.

* Atomic writes: a reader, or a crash, never sees a half-written file. The one implementation used for configs,
  metrics, checkpoint metadata, team files, tables, figures and GIFs.
* :func:`check_output_file` / :func:`check_output_dir`: is a path one we can write (right extension, its folder
  exists and accepts files)? Called before anything is computed, so a bad ``--out`` costs no work and leaves
  nothing behind.
* :func:`read_text` and :func:`load_yaml`: a user's file as text (missing, a folder or binary: one line naming it)
  and YAML with YAML 1.2 numbers (``5e-1`` and ``1.0e30`` are floats, not strings as in PyYAML's YAML 1.1).
* :func:`source_revision`: the commit the code runs from, printed beside results (quickstart, reproduce reports).
"""

from __future__ import annotations

import functools
import json
import os
import re
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import yaml

__all__ = [
    "atomic_write",
    "atomic_write_text",
    "atomic_write_bytes",
    "write_json_atomic",
    "check_output_file",
    "check_output_dir",
    "read_text",
    "load_yaml",
    "source_revision",
]


def atomic_write(path: str | os.PathLike, write: Callable[[IO[Any]], None], *, binary: bool = False) -> Path:
    """Calls ``write(file)`` on a temporary file in ``path``'s directory, then renames it onto ``path``.

    If ``write`` raises, the temporary file is removed, ``path`` is left as it was and the error propagates.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise ValueError(f"cannot write {str(path)!r}: directory {str(directory)!r} does not exist")
    descriptor, temporary = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        text_options = {} if binary else {"encoding": "utf-8", "newline": ""}
        with os.fdopen(descriptor, "wb" if binary else "w", **text_options) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        # mkstemp creates the file private (0600); give it the permissions a plain write would (keep an existing
        # file's mode).
        os.chmod(temporary, path.stat().st_mode & 0o777 if path.exists() else 0o644)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.remove(temporary)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Writes ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda f: f.write(text))


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Writes ``data`` to ``path`` atomically."""
    return atomic_write(path, lambda f: f.write(data), binary=True)


def write_json_atomic(path: str | os.PathLike, data: Any) -> Path:
    """Writes ``data`` as indented JSON atomically (NaN/inf rejected: JSON has no such numbers)."""
    return atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


# ------------------------------------------------------------------------------------------------ output paths


def _check_writable_directory(directory: Path, path: str | os.PathLike, what: str) -> None:
    """Raises a one-line ValueError unless a file can be created in ``directory`` (probed: permission bits say
    nothing for root, read-only mounts or /proc)."""
    try:
        descriptor, probe = tempfile.mkstemp(dir=directory, prefix=".cashmarl-write-check-")
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise ValueError(f"{what} {str(path)!r}: cannot write into {str(directory)!r} ({reason})") from None
    os.close(descriptor)
    os.remove(probe)


def check_output_file(path: str | os.PathLike, *, what: str = "output", suffixes: tuple[str, ...] = ()) -> Path:
    """Checks that ``path`` can be written as a file, before any work: its extension is one of ``suffixes`` (if
    given), it is not a folder, and its folder exists and accepts new files. Writes nothing.

    Raises:
      ValueError: one line naming ``what`` (e.g. ``--json``), the path and what is wrong.
    """
    out = Path(path)
    if suffixes and out.suffix.lower() not in suffixes:
        raise ValueError(f"{what} {str(path)!r} must end in {' or '.join(suffixes)}")
    if out.is_dir():
        raise ValueError(f"{what} {str(path)!r} is a directory; give a file name")
    directory = out.parent if str(out.parent) else Path(".")
    if not directory.is_dir():
        kind = "is not a directory" if directory.exists() else "does not exist"
        raise ValueError(f"{what} {str(path)!r}: directory {str(directory)!r} {kind}")
    _check_writable_directory(directory, path, what)
    return out


def check_output_dir(path: str | os.PathLike, *, what: str = "output folder") -> Path:
    """Checks that ``path`` is, or can be created as, a folder we can write into, before any work: it is not a
    file, and its nearest existing ancestor is a folder that accepts new entries. Creates nothing.

    Raises:
      ValueError: one line naming ``what`` (e.g. ``--run-dir``), the path and what is wrong.
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{what} {str(path)!r} exists and is not a directory")
    existing = out.absolute()
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"{what} {str(path)!r}: {str(existing)!r} is a file, not a directory")
    _check_writable_directory(existing, path, what)
    return out


# ------------------------------------------------------------------------------------------------ reading


def read_text(path: str | os.PathLike, *, what: str = "file") -> str:
    """The UTF-8 text of a user's file; a missing file, a folder or binary content is one ValueError line that
    names ``what`` and the path (never a ``UnicodeDecodeError`` or a traceback)."""
    path = Path(path)
    label = f"{what} {str(path)!r}" if what != "file" else f"file {str(path)!r}"
    if path.is_dir():
        raise ValueError(f"{label} is a directory, not a file")
    if not path.is_file():
        raise ValueError(f"{label} does not exist")
    try:
        data = path.read_bytes()
    except OSError as error:
        raise ValueError(f"{label} cannot be read ({error.strerror or type(error).__name__})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(
            f"{label} is not UTF-8 text (byte 0x{data[error.start]:02x} at position {error.start}); is it a binary "
            "file?"
        ) from None


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 floats: an exponent needs neither a dot nor a sign (``5e-1``,
    ``1e30``, ``1.0e30``). Integers and everything else resolve as before."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def load_yaml(text: str) -> Any:
    """Parses YAML text safely, with YAML 1.2 floats (see :class:`_Loader`); raises ``yaml.YAMLError``."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


@functools.cache
def source_revision() -> str:
    """The git commit of the installed source (``abc1234``, ``+dirty`` with uncommitted changes), or ``unknown``.

    Asked once per process and remembered: the command line asks when a command starts, so a long run records the
    commit its code was loaded from even if the checkout moves on while it runs."""
    root = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"
    return commit + ("+dirty" if dirty else "")
