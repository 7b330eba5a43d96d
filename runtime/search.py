"""``python -m runtime.search``: the command line of ``runtime.studies.search``."""

import sys

from runtime.studies.search import main

if __name__ == "__main__":
    sys.exit(main())
