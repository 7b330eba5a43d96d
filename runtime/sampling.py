"""``python -m runtime.sampling``: the command line of ``runtime.studies.sampling``."""

import sys

from runtime.studies.sampling import main

if __name__ == "__main__":
    sys.exit(main())
