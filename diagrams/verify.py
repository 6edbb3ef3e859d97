"""The stability-verification report (Lyapunov equation, margins, LMI certificates).

The same as ``rspm verify``; run as ``python diagrams/verify.py --help``. It runs on this
process's C allocator; ``rspm verify`` first moves onto mimalloc (README, Speed).
"""

import sys

from rspm_drake.cli import main

if __name__ == "__main__":
    sys.exit(main(["verify", *sys.argv[1:]]))
