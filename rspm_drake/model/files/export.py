"""Writing a robot description as a model file: SDFormat, MJCF or URDF.

``model_text(params, format)`` is the file's text; ``export_model`` writes it atomically and
never replaces an existing file unless asked. Both follow ``params`` as given (nominal,
``perturbed``, or ``with_payload`` merging the foot into the MP); ``foot`` instead adds the
foot as its own body welded to the MP, as the prototype's ``payload`` does.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from rspm_drake.errors import ModelFileError
from rspm_drake.io import write_text_atomic
from rspm_drake.model.files.mjcf import mjcf_text
from rspm_drake.model.files.sdf import sdf_text
from rspm_drake.model.files.urdf import urdf_text
from rspm_drake.model.params import RobotParams
from rspm_drake.model.tree import tree_description

FORMATS = ("sdf", "mjcf", "urdf")
SUFFIXES = {"sdf": ".sdf", "mjcf": ".xml", "urdf": ".urdf"}  # the usual file names
ROOT_ELEMENTS = {"sdf": "sdf", "mujoco": "mjcf", "robot": "urdf"}  # root tag -> format
_WRITERS = {"sdf": sdf_text, "mjcf": mjcf_text, "urdf": urdf_text}


def check_format(format_name) -> str:
    """``format_name`` if it is one of ``FORMATS``, else ModelFileError naming them."""
    if format_name not in FORMATS:
        raise ModelFileError(
            f"model format {format_name!r} is not known; expected one of {list(FORMATS)}"
        )
    return format_name


def model_text(
    params: RobotParams, format_name: str, foot=None, source: str = "a RobotParams"
) -> str:
    """The model file of ``params`` in ``format_name`` ("sdf", "mjcf" or "urdf"), as text.

    Parameters
    ----------
    params : RobotParams
    format_name : str
        "sdf" (Drake: tree + ``drake:ball_constraint``), "mjcf" (MuJoCo: tree + ``connect``
        equalities + motors) or "urdf" (the open tree).
    foot : (mass, com, inertia), optional
        The foot as its own body welded to the MP (``tree.tree_description``).
    source : str
        Where the description came from, for the file's header comment.

    Raises
    ------
    ModelFileError
        Unknown format.
    WorkspaceError
        The description cannot be assembled at the home pose.
    """
    writer = _WRITERS[check_format(format_name)]
    return writer(tree_description(params, foot), source)


def export_model(
    params: RobotParams,
    format_name: str,
    path: str | os.PathLike,
    overwrite: bool = False,
    foot=None,
    source: str = "a RobotParams",
) -> Path:
    """Write ``model_text(params, format_name, foot, source)`` to ``path``; returns the path.

    The file appears whole or not at all (a temporary file and a rename).

    Parameters
    ----------
    params : RobotParams
    format_name : str
        "sdf", "mjcf" or "urdf" (:func:`model_text`).
    path : path
        The file to write (its folder is created if missing).
    overwrite : bool
        Replace an existing file.
    foot : (mass, com, inertia), optional
        The foot as its own body welded to the MP (``tree.tree_description``).
    source : str
        Where the description came from, for the file's header comment.

    Raises
    ------
    ModelFileError
        Unknown format.
    FileExistsError
        ``path`` exists and ``overwrite`` is false, or it is a directory.
    WorkspaceError
        The description cannot be assembled at the home pose (nothing is written).
    """
    check_format(format_name)
    path = Path(path)
    if path.is_dir():
        raise FileExistsError(f"{path} is a directory; expected a model file name")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True (--overwrite) to replace it")
    write_text_atomic(path, model_text(params, format_name, foot, source))
    return path


def model_format(path: str | os.PathLike) -> str:
    """The format of the model file at ``path``, from its root element.

    Raises
    ------
    ModelFileError
        Not XML, or a root element other than <sdf>, <mujoco> and <robot>.
    """
    try:
        _, root = next(ET.iterparse(str(path), events=("start",)))
    except ET.ParseError as e:
        raise ModelFileError(f"{path} is not a model file: not well-formed XML ({e})") from e
    if root.tag not in ROOT_ELEMENTS:
        raise ModelFileError(
            f"{path} has the root element <{root.tag}>; expected <sdf> (SDFormat), "
            "<mujoco> (MJCF) or <robot> (URDF)"
        )
    return ROOT_ELEMENTS[root.tag]
