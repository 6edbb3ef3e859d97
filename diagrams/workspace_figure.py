"""The workspace map of the paper's robot: figure and table.

The same as ``rspm workspace``; run as ``python diagrams/workspace_figure.py --help``. It runs
on this process's C allocator; ``rspm workspace`` first moves onto mimalloc (README, Speed).
"""

import sys

from rspm_drake.cli import main

if __name__ == "__main__":
    sys.exit(main(["workspace", *sys.argv[1:]]))
