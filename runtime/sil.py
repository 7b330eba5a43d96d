"""``python -m runtime.sil``: the command line of ``runtime.deploy.sil``."""

import sys

from runtime.deploy.sil import main

if __name__ == "__main__":
    sys.exit(main())
