"""Model files of the RSPM: SDFormat, MJCF and URDF written from a robot description, and the
check that a file (possibly edited by hand) still matches the description it came from.

    from rspm_drake.model.files import export_model, check_model_file

    export_model(robot, "sdf", "rspm.sdf")  # Drake: Parser -> discrete SAP plant
    export_model(robot, "mjcf", "rspm.xml")  # MuJoCo: connect constraints close the loops
    export_model(robot, "urdf", "rspm.urdf")  # the open tree, for tools without loops
    mismatches = check_model_file("rspm.sdf", robot)  # [] when the file matches

``rspm export`` is the command line of the same functions.
"""

from rspm_drake.model.files.check import (
    Mismatch,
    add_checked_sdf,
    check_model_file,
    first_mismatch_message,
)
from rspm_drake.model.files.export import FORMATS, export_model, model_format, model_text

__all__ = [
    "FORMATS",
    "Mismatch",
    "add_checked_sdf",
    "check_model_file",
    "export_model",
    "first_mismatch_message",
    "model_format",
    "model_text",
]
