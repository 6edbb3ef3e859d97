"""Meshcat HTML animations of the Fig. 18 motions (PC on the prototype, with the foot).

The same as ``rspm animate``; run as ``python diagrams/animate.py --help``. It runs on this
process's C allocator; ``rspm animate`` first moves onto mimalloc (README, Speed).
"""

import sys

from rspm_drake.cli import main

if __name__ == "__main__":
    sys.exit(main(["animate", *sys.argv[1:]]))
