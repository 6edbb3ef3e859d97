"""Write the robot description as a model file (SDFormat, MJCF, URDF), or check one.

The same as ``rspm export``; run as ``python diagrams/export_model.py --help``, e.g.
``python diagrams/export_model.py --format sdf --out rspm.sdf``.
"""

import sys

from rspm_drake.cli import main

if __name__ == "__main__":
    sys.exit(main(["export", *sys.argv[1:]]))
