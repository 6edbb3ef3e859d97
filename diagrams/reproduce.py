"""Reproduce the paper: Tables IV and V on the Drake prototype, then the verification.

The same as ``rspm reproduce``; run as ``python diagrams/reproduce.py --help``. It runs on this
process's C allocator; ``rspm reproduce`` first moves onto mimalloc (README, Speed).
"""

import sys

from rspm_drake.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", *sys.argv[1:]]))
