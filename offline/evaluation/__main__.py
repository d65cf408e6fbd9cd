"""``python -m offline.evaluation evaluate ...``."""

import sys

from offline.evaluation.cli import main

sys.exit(main())
