"""The fault-injection matrix of the safety layer: table, report and figure.

The same as ``rspm faults``; run as ``python diagrams/faults.py --out DIR`` (``--quick`` for
the tests' short version). It runs on this process's C allocator; ``rspm faults`` first moves
onto mimalloc (README, Speed).
"""

import sys

from rspm_drake.cli import main

if __name__ == "__main__":
    sys.exit(main(["faults", *sys.argv[1:]]))
