"""``python -m shared_control.cli``: the ``shared-control`` command."""

import sys

from shared_control.cli import main

sys.exit(main())
