"""``python -m runtime.animate``: the command line of ``runtime.viz.animate``."""

import sys

from runtime.viz.animate import main

if __name__ == "__main__":
    sys.exit(main())
