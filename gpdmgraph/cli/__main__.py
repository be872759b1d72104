"""``python -m gpdmgraph.cli``."""

import sys

from gpdmgraph.cli import main

sys.exit(main())
