"""``python -m runtime.package``: the command line of ``runtime.deploy.package``."""

import sys

from runtime.deploy.package import main

if __name__ == "__main__":
    sys.exit(main())
