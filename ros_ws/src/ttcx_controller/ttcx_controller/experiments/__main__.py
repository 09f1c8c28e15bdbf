"""``python -m ttcx_controller.experiments``: the command line (``cli.main``)."""

import sys

from .cli import main

sys.exit(main())
