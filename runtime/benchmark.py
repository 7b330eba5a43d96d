"""``python -m runtime.benchmark``: the command line of ``runtime.bench.benchmark``."""

import sys

from runtime.bench.benchmark import main

if __name__ == "__main__":
    sys.exit(main())
