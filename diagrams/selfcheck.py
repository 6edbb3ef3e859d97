"""Check the model against its reference values, its identities and Drake.

The same as ``rspm selfcheck``; run as ``python diagrams/selfcheck.py --help``. It runs on this
process's C allocator; ``rspm selfcheck`` first moves onto mimalloc (README, Speed).
"""

import sys

from rspm_drake.cli import main

if __name__ == "__main__":
    sys.exit(main(["selfcheck", *sys.argv[1:]]))
