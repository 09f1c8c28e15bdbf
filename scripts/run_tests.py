#!/usr/bin/env python3
"""Run the TTC-X test suite (called by ./ttcx test and ./ttcx test-all, in the TTC-X env).

    run_tests.py [--all] [pytest args...]

Without --all, tests marked ``slow`` are skipped (the default run stays well under 20 minutes).
Each test that starts processes picks its own free ROS_DOMAIN_ID (tests/conftest.py); this run
also gets one, so stray nodes of the runner itself never meet another run. A run that collects
no test fails: a suite that checks nothing must not pass.
"""

import os
from pathlib import Path
import sys

from ttcx_bringup.launcher import pick_domain
import pytest

ROOT = Path(__file__).resolve().parent.parent


def main(argv):
    run_all = '--all' in argv
    args = [a for a in argv if a != '--all']
    if not run_all and not any(a == '-m' or a.startswith('-m') for a in args):
        args = ['-m', 'not slow'] + args
    os.environ.setdefault('ROS_DOMAIN_ID', str(pick_domain()))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.chdir(ROOT)
    code = pytest.main(args)
    if code == pytest.ExitCode.NO_TESTS_COLLECTED:
        print('run_tests: no test was collected: failing on purpose', file=sys.stderr)
        return 1
    return int(code)


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
