"""``python -m tmps``: the ``tmps`` command (the sweep's child runs start it this way)."""

import sys

from tmps.cli import main

sys.exit(main())
