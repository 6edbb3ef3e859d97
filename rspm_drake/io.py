"""Result files: atomic writes into output folders that are never overwritten silently."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from rspm_drake.params import write_text_atomic

__all__ = ["prepare_out_dir", "save_figure", "write_json", "write_text_atomic"]


def prepare_out_dir(path: str | os.PathLike, force: bool = False) -> Path:
    """Create the output folder ``path``; refuse a non-empty one unless ``force``.

    Raises FileExistsError naming the folder, so a CLI can tell the user to pass --force.
    """
    path = Path(path)
    if path.exists() and any(path.iterdir()) and not force:
        raise FileExistsError(f"{path} exists and is not empty; pass --force to write into it")
    path.mkdir(parents=True, exist_ok=True)
    return path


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
    path = Path(path)
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=False) + "\n")
    return path
