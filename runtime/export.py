"""``python -m runtime.export``: the command line of ``runtime.io.export``."""

import sys

from runtime.io.export import main

if __name__ == "__main__":
    sys.exit(main())
