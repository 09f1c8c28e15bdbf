"""``python -m ttcx_bringup GRAPH``: the launcher (``ttcx_bringup.launcher``)."""

import sys

from .launcher import main

sys.exit(main())
