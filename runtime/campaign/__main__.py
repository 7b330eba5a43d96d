"""``python -m runtime.campaign``."""

import sys

from runtime.campaign.cli import main

sys.exit(main())
