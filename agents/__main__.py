"""``python -m agents`` runs ``slam-compare``."""

import sys

from agents.experiment.compare_cli import main

sys.exit(main())
