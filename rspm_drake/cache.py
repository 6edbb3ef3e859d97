"""A content-keyed cache of result folders, so that a second ``rspm reproduce`` with nothing
changed reuses its runs and its verification instead of recomputing them.

An entry's key is the sha256 of what made it: the kind of result, its inputs (a scenario's
every field and its robot, the overrides, a configuration) and the *code*: the bytes of every
source and data file of the package (``rspm_drake`` and ``rspm_drake.analysis``) with the
versions of Python and of the numerical dependencies. A changed input or a changed line of
the toolkit is a new key, so an entry is never trusted across a change; the folder
(``$RSPM_CACHE_DIR``, default ``~/.cache/rspm-drake``) is safe to delete at any time, and
``RSPM_CACHE=0`` turns the cache off. Entries are written to a temporary folder and renamed
into place, so a reader never sees half an entry.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import importlib.util
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

__all__ = ["code_key", "enabled", "entry_key", "restore", "root", "store"]

CODE_SUFFIXES = (".py", ".yaml", ".json", ".xml", ".sdf", ".urdf")
DEPENDENCIES = ("numpy", "scipy", "drake", "numba", "cvxpy", "clarabel", "python-flint")


def enabled() -> bool:
    """False when ``RSPM_CACHE=0``."""
    return os.environ.get("RSPM_CACHE", "1") != "0"


def root() -> Path:
    """The cache folder: ``$RSPM_CACHE_DIR`` or ``~/.cache/rspm-drake``."""
    return Path(os.environ.get("RSPM_CACHE_DIR") or Path.home() / ".cache" / "rspm-drake")


def _source_folders() -> list[Path]:
    folders = [Path(__file__).resolve().parent]
    analysis = importlib.util.find_spec("rspm_drake.analysis")
    if analysis is not None and analysis.submodule_search_locations:
        folders += [Path(p).resolve() for p in analysis.submodule_search_locations]
    return sorted(set(folders))


def _version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "absent"


@functools.cache
def code_key() -> str:
    """sha256 of every source and data file of the package (its path and bytes), the Python
    version and the dependencies' versions."""
    digest = hashlib.sha256(sys.version.encode())
    for name in DEPENDENCIES:
        digest.update(f"{name}={_version(name)}".encode())
    for folder in _source_folders():
        for path in sorted(folder.rglob("*")):
            if path.suffix in CODE_SUFFIXES and "__pycache__" not in path.parts:
                digest.update(path.relative_to(folder.parent).as_posix().encode())
                digest.update(path.read_bytes())
    return digest.hexdigest()


def entry_key(kind: str, inputs) -> str:
    """The key of a ``kind`` of result made from ``inputs`` (JSON-able; other objects by
    ``repr``) by this code."""
    text = json.dumps([kind, code_key(), inputs], sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def _entry(kind: str, key: str) -> Path:
    return root() / kind / key


def restore(kind: str, key: str, target: Path) -> bool:
    """Copy the entry into ``target`` (replaced, through a staging folder); whether there
    was one.

    Parameters
    ----------
    kind : str
        The kind of result (its folder under :func:`root`).
    key : str
        The entry's key (:func:`entry_key`).
    target : path
        The folder to fill; an existing one is replaced, a missing parent is created.

    Returns
    -------
    bool
        False, leaving ``target`` as it was, when there is no such entry or the cache is
        off (``RSPM_CACHE=0``).
    """
    entry = _entry(kind, key)
    if not (enabled() and entry.is_dir()):
        return False
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.cached-"))
    try:
        shutil.copytree(entry, staging / "entry")
        if target.exists():
            shutil.rmtree(target)
        os.replace(staging / "entry", target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return True


def store(kind: str, key: str, source: Path) -> None:
    """Keep a copy of the folder ``source`` as the entry (written whole, then renamed).

    Parameters
    ----------
    kind : str
        The kind of result (its folder under :func:`root`).
    key : str
        The entry's key (:func:`entry_key`).
    source : path
        The result folder to copy. An entry already stored under ``key`` is kept; nothing
        is stored when the cache is off (``RSPM_CACHE=0``).
    """
    if not enabled():
        return
    entry = _entry(kind, key)
    entry.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=entry.parent, prefix=f".{key[:12]}.tmp-"))
    try:
        shutil.copytree(source, staging / "entry")
        if not entry.exists():
            os.replace(staging / "entry", entry)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
