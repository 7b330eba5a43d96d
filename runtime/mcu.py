"""``python -m runtime.mcu``: the command line of ``runtime.deploy.mcu``."""

import sys

from runtime.deploy.mcu import main

if __name__ == "__main__":
    sys.exit(main())
