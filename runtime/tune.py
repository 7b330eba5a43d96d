"""``python -m runtime.tune``: the command line of ``runtime.studies.tuning``."""

import sys

from runtime.studies.tuning.cli import main

if __name__ == "__main__":
    sys.exit(main())
