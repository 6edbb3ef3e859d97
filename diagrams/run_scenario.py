"""Run the controllers of one scenario file on the Drake diagram; one run folder each.

The same as ``rspm run``; run as ``python diagrams/run_scenario.py --help``. It runs on this
process's C allocator; ``rspm run`` first moves onto mimalloc (README, Speed).
"""

import sys

from rspm_drake.cli import main

if __name__ == "__main__":
    sys.exit(main(["run", *sys.argv[1:]]))
