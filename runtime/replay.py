"""``python -m runtime.replay``: the command line of ``runtime.viz.replay``."""

import sys

from runtime.viz.replay import main

if __name__ == "__main__":
    sys.exit(main())
