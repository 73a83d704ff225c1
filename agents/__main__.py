"""``python -m agents`` runs ``slam-compare``."""

import sys

from agents.compare.cli import main

sys.exit(main())
