"""``python -m runtime.compare``: the command line of ``runtime.studies.compare``."""

import sys

from runtime.studies.compare import main

if __name__ == "__main__":
    sys.exit(main())
