"""``python -m dcsflow``: the ``dcsflow`` command."""

import sys

from .engine.cli import main

sys.exit(main())
