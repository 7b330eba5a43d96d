"""``python -m runtime.margin``: the command line of ``runtime.studies.margin``."""

import sys

from runtime.studies.margin import main

if __name__ == "__main__":
    sys.exit(main())
