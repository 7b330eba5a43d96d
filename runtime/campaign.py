"""``python -m runtime.campaign``: the command line of ``runtime.studies.campaign.cli``."""

import sys

from runtime.studies.campaign.cli import main

if __name__ == "__main__":
    sys.exit(main())
