#!/usr/bin/env python3
"""The script launcher (./ttcx launch GRAPH): a thin wrapper of ``ttcx_bringup.launcher``, whose
docstring describes the graph files (``python -m ttcx_bringup.launcher --help``)."""

import sys

from ttcx_bringup.launcher import main

if __name__ == '__main__':
    sys.exit(main())
