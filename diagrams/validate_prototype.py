"""Validate the closed-chain Drake prototype against the explicit model.

The same as ``rspm validate-prototype``; run as ``python diagrams/validate_prototype.py
--help``. It runs on this process's C allocator; ``rspm validate-prototype`` first moves onto
mimalloc (README, Speed).
"""

import sys

from rspm_drake.cli import main

if __name__ == "__main__":
    sys.exit(main(["validate-prototype", *sys.argv[1:]]))
