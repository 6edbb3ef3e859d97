"""Files: YAML read with the line of each value (for messages that name it), and result
files written atomically into output folders that are never overwritten silently."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from rspm_drake.schema import Document

__all__ = [
    "check_writable",
    "parse_yaml",
    "prepare_out_dir",
    "read_yaml",
    "read_yaml_document",
    "save_figure",
    "staged_directory",
    "write_json",
    "write_text_atomic",
]


def read_yaml(path: str | os.PathLike, error: type[Exception], kind: str):
    """The parsed YAML of ``path``; ``error`` (e.g. ScenarioError) names the file when it is
    missing ("no such ``kind`` file") or malformed.

    Parameters
    ----------
    path : path
        The YAML file.
    error : type of Exception
        Raised, naming the file, when it is missing or not valid YAML.
    kind : str
        What the file is, for the message: "scenario" gives "no such scenario file".
    """
    return read_yaml_document(path, error, kind).data


def read_yaml_document(path: str | os.PathLike, error: type[Exception], kind: str) -> Document:
    """The YAML of ``path`` with the line of each of its values (:func:`parse_yaml`); named
    ``str(path)`` in messages.

    Parameters
    ----------
    path : path
        The YAML file.
    error : type of Exception
        Raised, naming the file, when it is missing or not valid YAML.
    kind : str
        What the file is, for the message: "scenario" gives "no such scenario file".

    Returns
    -------
    rspm_drake.schema.Document

    Raises
    ------
    error
        "<path>: no such ``kind`` file", or malformed YAML.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError as e:
        raise error(f"{path}: no such {kind} file") from e
    return parse_yaml(text, str(path), error)


def parse_yaml(text: str, source: str, error: type[Exception]) -> Document:
    """``text`` parsed as ``yaml.safe_load`` does, with the line and column of every mapping
    key and list item (``schema.Document``), for messages that say where a bad value is.

    Parameters
    ----------
    text : str
        One YAML document.
    source : str
        What messages call it (the file's path).
    error : type of Exception
        Raised, naming ``source``, when ``text`` is not valid YAML.

    Returns
    -------
    rspm_drake.schema.Document
    """
    import yaml

    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        data = None if node is None else loader.construct_document(node)
        positions: dict[tuple, tuple[int, int]] = {}
        if node is not None:
            _record_positions(loader, node, (), positions, set())
    except yaml.YAMLError as e:
        raise error(f"{source}: malformed YAML: {e}") from e
    finally:
        loader.dispose()
    return Document(data, source, positions)


def _record_positions(loader, node, path: tuple, positions: dict, active: set) -> None:
    """Fill ``positions`` (path -> (line, column) from 1) below ``node``: a mapping entry at
    its key, a list item at the item. ``active`` holds the nodes being walked: an alias of
    an enclosing node (a recursive structure) is not walked again."""
    import yaml

    if id(node) in active:
        return
    active.add(id(node))
    if isinstance(node, yaml.MappingNode):  # merge keys (<<) are already flattened in
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                continue
            mark = key_node.start_mark
            positions[(*path, key)] = (mark.line + 1, mark.column + 1)
            _record_positions(loader, value_node, (*path, key), positions, active)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            mark = item.start_mark
            positions[(*path, index)] = (mark.line + 1, mark.column + 1)
            _record_positions(loader, item, (*path, index), positions, active)
    active.discard(id(node))


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (no torn files)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def check_writable(path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Raise FileExistsError unless ``path`` is absent, an empty folder, or ``overwrite``."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise FileExistsError(f"{path} exists and is not a directory")
    if path.exists() and any(path.iterdir()) and not overwrite:
        raise FileExistsError(f"{path} exists and is not empty; pass --overwrite to replace it")
    return path


def prepare_out_dir(path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Create the output folder ``path`` to write into; refuse a non-empty one unless asked."""
    path = check_writable(path, overwrite)
    path.mkdir(parents=True, exist_ok=True)
    return path


@contextmanager
def staged_directory(target: str | os.PathLike, overwrite: bool = False) -> Iterator[Path]:
    """Yield a fresh staging folder; on success it replaces ``target`` in one rename.

    Readers never see a half-written ``target``; a failure leaves ``target`` as it was. An
    existing non-empty ``target`` is refused unless ``overwrite``.
    """
    target = check_writable(target, overwrite)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.tmp-"))
    try:
        yield staging
        if target.exists():
            backup = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.old-"))
            os.replace(target, backup / "previous")
            os.replace(staging, target)
            shutil.rmtree(backup)
        else:
            os.replace(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def save_figure(figure, path: str | os.PathLike, **savefig_kwargs) -> Path:
    """Save a matplotlib figure through a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        figure.savefig(tmp, **savefig_kwargs)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json(path: str | os.PathLike, data) -> Path:
    """Write ``data`` as indented JSON to ``path`` atomically; returns the path."""
    path = Path(path)
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=False) + "\n")
    return path
